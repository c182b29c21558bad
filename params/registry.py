"""Parameter declarations, their validation, and the store of current values.

A subsystem declares its parameters as a tuple of `ParamDef` next to the code that
reads them; `params.catalog` gathers those tuples; the MAVLink parameter service,
the parameter file and `corral params` all read the one resulting table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

from params.atomic import atomic_write_text

NAME_MAX_LEN = 16

#: The closed list of units a parameter may declare ("" means dimensionless).
UNITS: dict[str, str] = {
    "": "dimensionless",
    "m": "metres",
    "m/s": "metres per second",
    "m/s/s": "metres per second squared",
    "s": "seconds",
    "ms": "milliseconds",
    "Hz": "hertz",
    "deg": "degrees",
    "deg/s": "degrees per second",
    "rad": "radians",
    "rad/s": "radians per second",
    "%": "percent",
    "N": "newtons",
    "1/s": "per second",
    "s/rad": "seconds per radian",
}


class ParamType(Enum):
    INT32 = "INT32"
    REAL32 = "REAL32"


class ParamError(ValueError):
    """A parameter value or declaration that cannot be accepted."""


@dataclass(frozen=True)
class ParamDef:
    name: str
    type: ParamType
    default: float
    min: float
    max: float
    units: str
    description: str
    reboot_required: bool = False
    values: tuple[tuple[int, str], ...] = ()
    """For enumerations: the accepted values and their meaning."""

    def check_declaration(self) -> None:
        if not self.name or len(self.name) > NAME_MAX_LEN:
            raise ParamError(f"{self.name!r}: name must be 1..{NAME_MAX_LEN} characters")
        if not self.name.replace("_", "").isalnum() or self.name.upper() != self.name:
            raise ParamError(f"{self.name!r}: name must be upper-case letters, digits and _")
        if self.units not in UNITS:
            raise ParamError(f"{self.name}: unknown units {self.units!r}")
        if not self.description:
            raise ParamError(f"{self.name}: missing description")
        if not self.min <= self.max:
            raise ParamError(f"{self.name}: min {self.min} > max {self.max}")
        self.validate(self.default)

    def validate(self, value: float) -> float:
        """The value as stored, or `ParamError` saying why it is refused."""
        if not isinstance(value, int | float) or math.isnan(value) or math.isinf(value):
            raise ParamError(f"{self.name}: {value} is not a finite number")
        if self.type is ParamType.INT32:
            if value != int(value):
                raise ParamError(f"{self.name}: {value} is not an integer")
            value = int(value)
        else:
            value = float(value)
        if not self.min <= value <= self.max:
            raise ParamError(
                f"{self.name}: {value:g} outside {self.min:g}..{self.max:g} {self.units}".rstrip()
            )
        if self.values and int(value) not in {v for v, _ in self.values}:
            allowed = ", ".join(f"{v}={label}" for v, label in self.values)
            raise ParamError(f"{self.name}: {value:g} is not one of {allowed}")
        return value


def check_catalog(defs: Iterable[ParamDef]) -> list[ParamDef]:
    """Validate each declaration and refuse colliding names."""
    seen: dict[str, ParamDef] = {}
    for d in defs:
        d.check_declaration()
        if d.name in seen:
            raise ParamError(f"parameter {d.name} declared twice")
        seen[d.name] = d
    return sorted(seen.values(), key=lambda d: d.name)


class ParamStore:
    """Current values of a fixed set of parameters, persisted to one file.

    The set and its order never change after construction, so the MAVLink index of
    a parameter is stable for the life of the process.
    """

    def __init__(self, defs: Iterable[ParamDef], path: Path | None = None) -> None:
        self.defs: list[ParamDef] = check_catalog(defs)
        self._by_name = {d.name: d for d in self.defs}
        self._values: dict[str, float] = {d.name: d.default for d in self.defs}
        self._listeners: list[Callable[[str, float], None]] = []
        self.path = path
        if path is not None and path.exists():
            self._values.update(read_param_file(path, self._by_name))

    def __contains__(self, name: str) -> bool:
        return name in self._by_name

    def __len__(self) -> int:
        return len(self.defs)

    def index_of(self, name: str) -> int:
        return self.defs.index(self._by_name[name])

    def definition(self, name: str) -> ParamDef:
        return self._by_name[name]

    def get(self, name: str) -> float:
        return self._values[name]

    def set(self, name: str, value: float) -> float:
        """Validate, store and persist; the old value stays if this raises."""
        d = self._by_name.get(name)
        if d is None:
            raise ParamError(f"no parameter named {name!r}")
        stored = d.validate(value)
        if stored == self._values[name]:
            return stored
        self._values[name] = stored
        if self.path is not None:
            write_param_file(self.path, self._values, self.defs)
        for listener in self._listeners:
            listener(name, stored)
        return stored

    def on_change(self, listener: Callable[[str, float], None]) -> None:
        self._listeners.append(listener)


def read_param_file(path: Path, defs: dict[str, ParamDef]) -> dict[str, float]:
    """Parse `NAME VALUE` lines; a bad line raises naming the file and line."""
    values: dict[str, float] = {}
    for lineno, raw in enumerate(path.read_text().splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        where = f"{path}:{lineno}"
        if len(parts) != 2:
            raise ParamError(f"{where}: expected 'NAME VALUE', got {raw!r}")
        name, text = parts
        if name not in defs:
            raise ParamError(f"{where}: unknown parameter {name!r}")
        try:
            value = float(text)
        except ValueError:
            raise ParamError(f"{where}: {text!r} is not a number") from None
        try:
            values[name] = defs[name].validate(value)
        except ParamError as e:
            raise ParamError(f"{where}: {e}") from None
    return values


def write_param_file(path: Path, values: dict[str, float], defs: list[ParamDef]) -> None:
    """Write every value atomically: temp file in the same folder, fsync, rename."""
    lines = ["# Corral parameters: NAME VALUE (written by the vehicle; edit while it is off)"]
    for d in defs:
        v = values[d.name]
        lines.append(f"{d.name} {int(v) if d.type is ParamType.INT32 else repr(float(v))}")
    atomic_write_text(path, "\n".join(lines) + "\n")
