"""labkit: the car–trailer stability lab (TSFS02 computer exercise 5) in Python."""
from .linear_model import LinearModel, ModelError, ModelFileError
from .params import Params, ParamsError, load_params

__all__ = ["LinearModel", "ModelError", "ModelFileError", "Params", "ParamsError", "load_params"]
