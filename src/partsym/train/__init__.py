"""Training the patch encoder (paper §3.3): SymCL and SymML.

:mod:`.views` (SymCL view pairs and augmentations), :mod:`.data` (training data
and its fingerprint), :mod:`.losses`, :mod:`.metrics`, :mod:`.checkpoints`,
:mod:`.loop` (the training loop, ``train_symcl``, ``train_symml``).
"""

import importlib
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the real names, for type checkers
    from partsym.train.data import IcpShape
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

# Where each public name lives. The submodules are imported on first use, so that
# ``partsym.train.data`` (read by the artefact stores of every workflow job) does not
# import torch with the training loop.
_HOME = {
    "IcpShape": "data",
    **dict.fromkeys(
        (
            "encoder_config",
            "learning_rate",
            "read_train_log",
            "resolve_device",
            "save_untrained_encoder",
            "train_symcl",
            "train_symml",
            "untrained_encoder",
        ),
        "loop",
    ),
    **dict.fromkeys(
        ("LATENT_EPS", "TARGET_EPS", "cosine_distance_matrix", "log_ratio_loss", "nt_xent_loss"),
        "losses",
    ),
    **dict.fromkeys(
        ("average_precision", "latent_distances", "pooled_retrieval_metrics", "retrieval_metrics"),
        "metrics",
    ),
}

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


def __getattr__(name: str):
    if name in _HOME:
        return getattr(importlib.import_module(f"partsym.train.{_HOME[name]}"), name)
    raise AttributeError(f"module 'partsym.train' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
