"""partsym: partial extrinsic symmetry detection in 3D shapes."""

from partsym.errors import InputError, PartsymError

__version__ = "0.1.0"

__all__ = ["InputError", "PartsymError", "__version__"]
