"""partsym: partial extrinsic symmetry detection in 3D shapes."""

from partsym.errors import InputError, PartsymError

__version__ = "0.1.0"

__all__ = ["InputError", "PartsymError", "__version__", "embed", "load_encoder"]


def __getattr__(name: str):
    # torch is imported only when the encoder API is first used.
    if name in ("embed", "load_encoder"):
        from partsym.nn import encoder

        return getattr(encoder, name)
    raise AttributeError(f"module 'partsym' has no attribute {name!r}")
