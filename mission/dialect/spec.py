"""The chain-formation commands as `corral.xml` declares them: one reading of the XML that
the upload checks (`mission.chain`) and the QGC metadata (`mission.dialect.qgc`) share, so a
range or label is written once, in the dialect."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache

from mission.dialect.build import XML_PATH


@dataclass(frozen=True)
class ParamSpec:
    index: int
    label: str
    description: str
    units: str = ""
    min_value: float = -math.inf
    max_value: float = math.inf
    whole: bool = False
    """increment="1": an id or a count, so a fraction is a mistake."""
    default: float = 0.0
    enum: str = ""

    @property
    def nan_allowed(self) -> bool:
        """NaN is MAVLink's "unset" only where the dialect gives NaN as the default."""
        return math.isnan(self.default)


@dataclass(frozen=True)
class CommandSpec:
    id: int
    name: str
    description: str
    has_location: bool
    is_destination: bool
    params: tuple[ParamSpec, ...]

    def param(self, index: int) -> ParamSpec | None:
        return next((p for p in self.params if p.index == index), None)


@dataclass(frozen=True)
class EnumSpec:
    name: str
    entries: tuple[tuple[int, str, str], ...]
    """(value, name, description)."""


def _float(attr: str | None, otherwise: float) -> float:
    return otherwise if attr is None else float(attr)


@cache
def commands() -> tuple[CommandSpec, ...]:
    """The MAV_CMD entries corral.xml adds, in id order."""
    root = ET.parse(XML_PATH).getroot()
    out = []
    for entry in root.iterfind("./enums/enum[@name='MAV_CMD']/entry"):
        params = tuple(
            ParamSpec(
                index=int(p.get("index", "0")),
                label=p.get("label", ""),
                description=(p.text or "").strip(),
                units=p.get("units", ""),
                min_value=_float(p.get("minValue"), -math.inf),
                max_value=_float(p.get("maxValue"), math.inf),
                whole=p.get("increment") == "1",
                default=_float(p.get("default"), 0.0),
                enum=p.get("enum", ""),
            )
            for p in entry.iterfind("param")
        )
        out.append(CommandSpec(
            id=int(entry.get("value", "0")),
            name=entry.get("name", ""),
            description=(entry.findtext("description") or "").strip(),
            has_location=entry.get("hasLocation") == "true",
            is_destination=entry.get("isDestination") == "true",
            params=params,
        ))
    return tuple(sorted(out, key=lambda c: c.id))


@cache
def enums() -> dict[str, EnumSpec]:
    """The non-MAV_CMD enums corral.xml defines (the params' `enum=` names)."""
    root = ET.parse(XML_PATH).getroot()
    return {
        e.get("name", ""): EnumSpec(e.get("name", ""), tuple(
            (int(x.get("value", "0")), x.get("name", ""),
             (x.findtext("description") or "").strip())
            for x in e.iterfind("entry")))
        for e in root.iterfind("./enums/enum") if e.get("name") != "MAV_CMD"
    }
