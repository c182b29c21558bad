"""One registry of every parameter: declared beside its owner, gathered by one catalog."""

from params.atomic import Notice, StateWriteError
from params.registry import ParamChange, ParamDef, ParamError, ParamStore, ParamType

__all__ = ["Notice", "ParamChange", "ParamDef", "ParamError", "ParamStore", "ParamType",
           "StateWriteError"]
