"""Neural networks: Vector-Neuron layers and the VN-DGCNN patch encoder.

``PatchEncoder`` maps a (512, 3) patch to an O(3)-, translation- and scale-invariant
``z`` in R^32; :func:`embed` runs it over many patches; :func:`save_encoder` and
:func:`load_encoder` read and write encoder files (config, weights, provenance).
See docs/encoder.md.
"""

from partsym.nn.edgeconv import knn_indices
from partsym.nn.encoder import EncoderConfig, PatchEncoder, embed, normalize_patches
from partsym.nn.weights import load_encoder, save_encoder, shipped_weights_path

__all__ = [
    "EncoderConfig",
    "PatchEncoder",
    "embed",
    "knn_indices",
    "load_encoder",
    "normalize_patches",
    "save_encoder",
    "shipped_weights_path",
]
