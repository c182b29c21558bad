"""Parameter declarations, their validation, and the store of current values.

A subsystem declares its parameters as a tuple of `ParamDef` next to the code that
reads them; `params.catalog` gathers those tuples; the MAVLink parameter service,
the parameter file and `corral params` all read the one resulting table.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import Enum
from functools import partial
from pathlib import Path

from params.atomic import (
    Notice,
    StateWriteError,
    load_state,
    notice,
    probe_writable,
    write_state,
)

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
    group: str = ""
    """The group a GCS files it under; empty: derived from the name's prefix."""
    decimal_places: int | None = None
    """Digits a GCS shows after the point; None: as many as the declaration needs."""
    increment: float | None = None
    """The step of a GCS's spin box; None: the GCS's own."""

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
        if self.decimal_places is not None and not 0 <= self.decimal_places <= 9:
            raise ParamError(f"{self.name}: decimal_places {self.decimal_places} outside 0..9")
        if self.increment is not None and not (math.isfinite(self.increment)
                                               and self.increment > 0):
            raise ParamError(f"{self.name}: increment {self.increment} must be a positive number")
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


FILE_FORMAT = 2
"""The parameter file's version, on its `FORMAT` line; `END <count>` closes the file."""

HEADER = ("# Corral parameters: NAME VALUE, one a line, written by the vehicle.\n"
          "# Edit only while it is off. Keep the FORMAT and END lines: END counts the\n"
          "# parameter lines, so a file cut short is refused, not half-loaded.\n")


@dataclass(frozen=True)
class ParamChange:
    """A validated change and the whole parameter file that records it (see `prepare`)."""

    name: str
    value: float
    data: bytes
    version: int
    """The store's version it was prepared on: committing it on a newer one would lose data."""


class ParamStore:
    """Current values of a fixed set of parameters, persisted to one file.

    The set and its order never change after construction, so the MAVLink index of
    a parameter is stable for the life of the process. A value changes in memory
    only after the file recording it was written. What went wrong with the file on
    start is in `notices`.
    """

    def __init__(self, defs: Iterable[ParamDef], path: Path | None = None) -> None:
        self.defs: list[ParamDef] = check_catalog(defs)
        self._by_name = {d.name: d for d in self.defs}
        self._values: dict[str, float] = {d.name: d.default for d in self.defs}
        self._listeners: list[Callable[[str, float], None]] = []
        self._version = 0
        self.path = path
        self.notices: list[Notice] = []
        self.unknown: dict[str, float] = {}
        """Names the file holds that this firmware does not declare: kept, written back."""
        self._in_file: set[str] = set()
        if path is not None:
            loaded, self.notices = load_state(
                path, partial(parse_param_file, defs=self._by_name), ParamError)
            if loaded is not None:
                self._values.update(loaded.values)
                self.unknown = dict(loaded.unknown)
                self._in_file = set(loaded.values)
                self.notices += [notice(logging.WARNING, text, short)
                                 for text, short in loaded.remarks]
            unwritable = probe_writable(path)
            if unwritable:
                self.notices.append(unwritable)
            elif loaded is not None and loaded.old_format:
                try:
                    write_state(path, param_file_bytes(self._values, self.defs, self.unknown))
                except StateWriteError as e:
                    self.notices.append(notice(logging.ERROR, str(e), f"{path.name}: not saved"))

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
        """Validate, persist, then store; the old value stays if this raises.

        Raises `ParamError` for a refused value, `StateWriteError` when the file
        could not be written (the value is then unchanged in memory too).
        """
        change = self.prepare(name, value)
        if change is None:
            return self._values[name]
        if self.path is not None:
            write_state(self.path, change.data)
        self.commit(change)
        return change.value

    def prepare(self, name: str, value: float) -> ParamChange | None:
        """The validated change and its file bytes, touching nothing; `None` if no change.

        With `commit`, this lets a runtime write the file (`write_state`) in a worker.
        """
        d = self._by_name.get(name)
        if d is None:
            raise ParamError(f"no parameter named {name!r}")
        stored = d.validate(value)
        if stored == self._values[name]:
            return None
        values = {**self._values, name: stored}
        return ParamChange(name, stored, param_file_bytes(values, self.defs, self.unknown),
                           self._version)

    def commit(self, change: ParamChange) -> None:
        """Store a prepared change once its file is written; tell the listeners."""
        if change.version != self._version:
            raise ParamError(f"{change.name}: change prepared on an older state; prepare again")
        self._values[change.name] = change.value
        self._version += 1
        if self.path is not None:
            self._in_file = set(self._by_name)  # the file now holds every value
        for listener in self._listeners:
            listener(change.name, change.value)

    def set_default(self, name: str, value: float) -> float:
        """Use `value` for this session unless the parameter file holds one; nothing is written.

        For a default that depends on how the vehicle was started (SITL numbers its
        boats 1..N through SYSID_THISMAV) which a GCS may still change for good: the
        GCS's PARAM_SET writes the file, and from then on the file's value wins.
        Returns the value in effect.
        """
        d = self._by_name.get(name)
        if d is None:
            raise ParamError(f"no parameter named {name!r}")
        stored = d.validate(value)
        if name in self._in_file or stored == self._values[name]:
            return self._values[name]
        self._values[name] = stored
        self._version += 1
        for listener in self._listeners:
            listener(name, stored)
        return stored

    def on_change(self, listener: Callable[[str, float], None]) -> None:
        self._listeners.append(listener)


@dataclass
class ParamFile:
    """What a parameter file holds."""

    values: dict[str, float] = field(default_factory=dict)
    unknown: dict[str, float] = field(default_factory=dict)
    remarks: list[tuple[str, str]] = field(default_factory=list)
    """(log text, short text) of what was accepted but is worth saying."""
    old_format: bool = False
    """No FORMAT line: written before files had one (or by hand)."""


def parse_param_file(path: Path, data: bytes, defs: dict[str, ParamDef]) -> ParamFile:
    """Parse `NAME VALUE` lines between `FORMAT 2` and `END <count>`.

    Raises `ParamError` naming the file and line for anything else: a byte that is
    not UTF-8, a line that is not a name and a number, a value the declaration
    refuses, a name given twice, no END line (a file cut short). A file with no
    FORMAT line is read as an older one, whose end cannot be checked. A name this
    firmware does not declare is kept and reported, not refused.
    """
    out = ParamFile()
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()
    seen_at: dict[str, int] = {}
    formatted = False
    end_line = 0
    for lineno, raw_bytes in enumerate(lines, start=1):
        where = f"{path}:{lineno}"
        try:
            raw = raw_bytes.decode("utf-8")
        except UnicodeDecodeError as e:
            raise ParamError(f"{where}: byte 0x{raw_bytes[e.start]:02x} at column "
                             f"{e.start + 1} is not UTF-8 text") from None
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if end_line:
            raise ParamError(f"{where}: text after the END line (line {end_line})")
        parts = line.replace(",", " ").split()
        if len(parts) != 2:
            raise ParamError(f"{where}: expected 'NAME VALUE', got {raw[:60]!r}")
        name, text = parts
        if name == "FORMAT":
            if seen_at or formatted:
                raise ParamError(f"{where}: FORMAT must be the first line after the comments")
            if text != str(FILE_FORMAT):
                raise ParamError(f"{where}: unknown file format {text[:20]!r}, "
                                 f"expected {FILE_FORMAT}")
            formatted = True
            continue
        if name == "END":
            if text != str(len(seen_at)):
                raise ParamError(f"{where}: END says {text[:20]!r} parameters, "
                                 f"the file holds {len(seen_at)}")
            end_line = lineno
            continue
        if not _is_param_name(name):
            raise ParamError(f"{where}: {name[:30]!r} is not a parameter name")
        if name in seen_at:
            raise ParamError(f"{where}: {name} given twice (first on line {seen_at[name]})")
        seen_at[name] = lineno
        try:
            value = float(text)
        except ValueError:
            raise ParamError(f"{where}: {text[:30]!r} is not a number") from None
        if name not in defs:
            if not math.isfinite(value):
                raise ParamError(f"{where}: {name}: {text[:30]!r} is not a finite number")
            out.unknown[name] = value
            out.remarks.append((f"{where}: unknown parameter {name} (not declared by this "
                                "firmware): kept in the file, not used",
                                f"Unknown param {name} kept"))
            continue
        try:
            out.values[name] = defs[name].validate(value)
        except ParamError as e:
            raise ParamError(f"{where}: {e}") from None
    if formatted and not end_line:
        raise ParamError(f"{path}:{len(lines) + 1}: no END line: the file was cut short")
    if not formatted:
        if not seen_at:
            raise ParamError(f"{path}:{len(lines) + 1}: empty parameter file")
        out.old_format = True
        out.remarks.append((f"{path}: no FORMAT line: read as an older file, whose end cannot "
                            "be checked; rewriting it in the new form (the old one is the .bak)",
                            f"{path.name}: old format, rewritten"))
    return out


def _is_param_name(name: str) -> bool:
    return (0 < len(name) <= NAME_MAX_LEN and name.isascii()
            and name.replace("_", "").isalnum() and name.upper() == name)


def param_file_bytes(values: dict[str, float], defs: list[ParamDef],
                     unknown: dict[str, float] | None = None) -> bytes:
    """Every value, then the undeclared names kept from the old file, then `END <count>`."""
    lines = [HEADER + f"FORMAT {FILE_FORMAT}"]
    for d in defs:
        v = values[d.name]
        lines.append(f"{d.name} {int(v) if d.type is ParamType.INT32 else repr(float(v))}")
    for name, v in (unknown or {}).items():
        lines.append(f"{name} {float(v)!r}")
    lines.append(f"END {len(defs) + len(unknown or {})}")
    return ("\n".join(lines) + "\n").encode()
