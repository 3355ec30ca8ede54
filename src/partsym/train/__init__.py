"""Training the patch encoder (paper §3.3): SymCL and SymML.

:mod:`.views` (SymCL view pairs and augmentations), :mod:`.data` (training data
and its fingerprint), :mod:`.losses`, :mod:`.metrics`, :mod:`.checkpoints`,
:mod:`.loop` (the training loop, ``train_symcl``, ``train_symml``).
"""

from partsym.train.data import (
    IcpShape,
)
from partsym.train.loop import (
    encoder_config,
    learning_rate,
    read_train_log,
    resolve_device,
    save_untrained_encoder,
    train_symcl,
    train_symml,
    untrained_encoder,
)
from partsym.train.losses import (
    LATENT_EPS,
    TARGET_EPS,
    cosine_distance_matrix,
    log_ratio_loss,
    nt_xent_loss,
)
from partsym.train.metrics import (
    average_precision,
    latent_distances,
    pooled_retrieval_metrics,
    retrieval_metrics,
)

__all__ = [
    "IcpShape",
    "LATENT_EPS",
    "TARGET_EPS",
    "average_precision",
    "cosine_distance_matrix",
    "encoder_config",
    "latent_distances",
    "learning_rate",
    "log_ratio_loss",
    "nt_xent_loss",
    "pooled_retrieval_metrics",
    "read_train_log",
    "resolve_device",
    "retrieval_metrics",
    "save_untrained_encoder",
    "train_symcl",
    "train_symml",
    "untrained_encoder",
]
