"""`corral run --check`: the config and the hardware it names, checked without starting.

Every problem is a line naming its key; the exit status is 0 only when there are none.
What cannot be judged from here (no node answering on a bus that opened) is a warning.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from autopilot_bridge.link import LinkError, parse_url
from mission.store import MissionStore
from params import ParamStore
from params.catalog import all_params


def check(config: dict[str, Any], path: Path | None) -> int:
    ok: list[str] = []
    warnings: list[str] = []
    errors: list[str] = []
    state = Path(config.get("state", {}).get("dir", "state/run"))
    _boards(config.get("boards", {}), _saved_params(state), ok, warnings, errors)
    _camera(config.get("camera", {}), ok, errors)
    _links(config.get("links", {}).get("urls", []), ok, errors)
    _state(state, ok, errors)
    if "dir" in config.get("log", {}):
        _writable("log.dir", Path(config["log"]["dir"]), ok, errors)
    key = config.get("links", {}).get("signing_key")
    if key is not None:
        _key_file(Path(key), ok, errors)
    for line in ok:
        print(f"ok: {line}")
    for line in warnings:
        print(f"warning: {line}")
    for line in errors:
        print(f"error: {line}", file=sys.stderr)
    print(f"corral run --check {path or '(no config)'}: "
          + ("passed" if not errors else f"{len(errors)} problem(s)"))
    return 0 if not errors else 2


def _saved_params(state: Path) -> ParamStore:
    """The parameters the boat will boot with (its defaults when the file is absent or
    bad: `_state` reports a bad file under its own key)."""
    try:
        return ParamStore(all_params(), state / "params.parm")
    except (ValueError, OSError):
        return ParamStore(all_params(), None)


def _boards(boards: dict[str, Any], params: ParamStore, ok: list[str], warnings: list[str],
            errors: list[str]) -> None:
    kind = boards.get("kind", "sim")
    if kind == "sim":
        ok.append("boards.kind = 'sim': simulated boards, no hardware")
        return
    if kind != "can":
        errors.append(f"boards.kind = {kind!r}: expected 'sim' or 'can'")
        return
    from companion.can.boards import CanBoardsConfig
    from companion.can.bus import BusError
    from companion.can.service import check_can

    try:
        fine, warned, wrong = check_can(boards, CanBoardsConfig.from_params(params))
    except BusError as e:
        errors.append(str(e))
        return
    ok.extend(fine)
    warnings.extend(warned)
    errors.extend(wrong)


def _camera(camera: dict[str, Any], ok: list[str], errors: list[str]) -> None:
    device = camera.get("device")
    if device is None:
        return
    if os.path.exists(device) and os.access(device, os.R_OK):
        ok.append(f"camera.device = {device!r}: present")
    else:
        errors.append(f"camera.device = {device!r}: no such device, or not readable")


def _links(urls: list[str], ok: list[str], errors: list[str]) -> None:
    for i, url in enumerate(urls):
        try:
            spec = parse_url(url)
        except LinkError as e:
            errors.append(f"links.urls[{i}] = {url!r}: {e}")
            continue
        if spec.kind == "serial" and not os.path.exists(spec.device):
            errors.append(f"links.urls[{i}] = {url!r}: no serial device {spec.device}")
        else:
            ok.append(f"links.urls[{i}] = {url!r}: {spec.kind}")


def _state(state: Path, ok: list[str], errors: list[str]) -> None:
    if not _writable("state.dir", state, ok, errors):
        return
    try:  # the files the boat will load, loaded now: a bad line is named here, not at sea
        ParamStore(all_params(), state / "params.parm")
        MissionStore(state / "missions.json")
    except (ValueError, OSError) as e:
        errors.append(f"state.dir = {str(state)!r}: {e}")


def _writable(key: str, directory: Path, ok: list[str], errors: list[str]) -> bool:
    probe = directory if directory.exists() else next(
        (p for p in directory.parents if p.exists()), Path("."))
    if not probe.is_dir():
        errors.append(f"{key} = {str(directory)!r}: {probe} is not a directory")
        return False
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as e:
        errors.append(f"{key} = {str(directory)!r}: not writable ({e.strerror})")
        return False
    ok.append(f"{key} = {str(directory)!r}: writable")
    return True


def _key_file(key: Path, ok: list[str], errors: list[str]) -> None:
    try:
        size = key.stat().st_size
        key.open("rb").close()
    except OSError as e:
        errors.append(f"links.signing_key = {str(key)!r}: {e.strerror}")
        return
    if size == 0:
        errors.append(f"links.signing_key = {str(key)!r}: empty")
    else:
        ok.append(f"links.signing_key = {str(key)!r}: readable")
