"""One registry of every parameter: declared beside its owner, gathered by one catalog."""

from params.registry import ParamDef, ParamError, ParamStore, ParamType

__all__ = ["ParamDef", "ParamError", "ParamStore", "ParamType"]
