"""State files: each is the old version or the new one, never half of each.

A state file (`params.parm`, `missions.json`) lives beside its backup (`<name>.bak`,
the previous version, rotated on every successful write). A file that does not
parse on start is renamed aside (`<name>.bad-<n>`, never overwritten) and the
backup is loaded instead; temporary files a crash left behind are removed. Every
such event becomes a `Notice`: logged at once, and handed to the MAVLink services
so the operator sees it as a STATUSTEXT.

Writes are synchronous, and that is a decision: a GCS waits for the PARAM_VALUE echo
or the MISSION_ACK anyway, and both must tell the truth about the disk, so the reply
cannot go out before the write is done. A write (temp file, fsync, two renames,
fsync of the folder) of the 0.6 kB parameter file took 12 ms median, 16 ms p95,
24 ms max over 200 sets on this machine's ext4; a 150-item mission (36 kB) 16 ms
median, 26 ms max. That happens only when a GCS changes something, in the I/O part
of the loop, never inside an autopilot step: at worst one 100 Hz sensor tick is
late, the 20 Hz inner loop is not. Stores split a change into `prepare` (pure: the
new bytes) and `commit` (memory, on the loop thread), so a runtime on slow storage
(an SD card) can run `write_state` in a worker between the two and reply on commit.
"""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

log = logging.getLogger("corral.state")

T = TypeVar("T")
STATUSTEXT_CHARS = 50


class StateWriteError(Exception):
    """A state file could not be written; the stored state is unchanged."""

    def __init__(self, path: Path, reason: str) -> None:
        super().__init__(f"cannot write {path}: {reason}")
        self.path = path
        self.reason = reason


@dataclass(frozen=True)
class Notice:
    """Something the operator must know about a state file."""

    level: int
    """A `logging` level: ERROR when data was set aside or cannot be saved."""
    text: str
    """The whole story for the log: names the file and, for a parse error, the line."""
    short: str
    """At most 50 characters, for a STATUSTEXT."""


def notice(level: int, text: str, short: str) -> Notice:
    """A notice, logged now."""
    log.log(level, "%s", text)
    return Notice(level, text, short[:STATUSTEXT_CHARS])


def backup_path(path: Path) -> Path:
    return path.with_name(path.name + ".bak")


def _temp_prefix(path: Path) -> str:
    return f".{path.name}."


def _fsync_dir(folder: Path) -> None:
    dir_fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def _write_temp(path: Path, data: bytes) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_temp_prefix(path), suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return tmp


def write_state(path: Path, data: bytes, keep_backup: bool = True) -> None:
    """Replace `path` by `data`; the previous version becomes `<name>.bak`.

    Order: temp file and fsync; `path` -> `.bak`; temp -> `path`; fsync the folder.
    A crash at any point leaves the old file, or no file and the old one as `.bak`
    (which the loader falls back to), or the new file. Raises `StateWriteError`.
    """
    try:
        tmp = _write_temp(path, data)
        try:
            if keep_backup and path.exists():
                os.replace(path, backup_path(path))
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        _fsync_dir(path.parent)
    except OSError as e:
        raise StateWriteError(path, e.strerror or str(e)) from None


def clean_temp_files(path: Path) -> list[Path]:
    """Remove the temporary files an interrupted write of `path` left behind."""
    if not path.parent.is_dir():
        return []
    removed = []
    for tmp in path.parent.glob(_temp_prefix(path) + "*.tmp"):
        try:
            tmp.unlink()
            removed.append(tmp)
        except OSError:
            pass
    return removed


def quarantine(path: Path) -> Path:
    """Rename a bad file aside as `<name>.bad-<n>`, never overwriting an earlier one."""
    n = 1
    while True:
        aside = path.with_name(f"{path.name}.bad-{n}")
        try:
            os.link(path, aside)  # fails if `aside` exists: nothing is ever overwritten
        except FileExistsError:
            n += 1
            continue
        except OSError:  # no hard links on this file system
            if aside.exists():
                n += 1
                continue
            os.rename(path, aside)
            return aside
        path.unlink()
        return aside


def probe_writable(path: Path) -> Notice | None:
    """Whether `path` could be written; a notice saying why not."""
    try:
        tmp = _write_temp(path, b"")
        Path(tmp).unlink()
    except OSError as e:
        return notice(logging.ERROR,
                      f"{path.parent} is not writable ({e.strerror or e}): changes to "
                      f"{path.name} will be refused until it is",
                      f"{path.name}: state dir not writable")
    return None


def load_state(path: Path, parse: Callable[[Path, bytes], T],
               error: type[Exception]) -> tuple[T | None, list[Notice]]:
    """Parse `path`, or its backup if `path` is bad or missing; `None` means use defaults.

    `parse` raises `error` naming the file and line; a file it refuses is set aside.
    When the backup is used, it is copied back to `path` so the next start is clean.
    """
    notices: list[Notice] = []
    removed = clean_temp_files(path)
    if removed:
        notices.append(notice(logging.WARNING,
                              f"removed {len(removed)} temporary file(s) of {path.name} "
                              "left by an interrupted write",
                              f"{path.name}: removed {len(removed)} stale temp file(s)"))
    backup = backup_path(path)
    bad = False
    for candidate in (path, backup):
        try:
            data = candidate.read_bytes()
        except FileNotFoundError:
            continue
        except OSError as e:
            notices.append(notice(logging.ERROR, f"cannot read {candidate}: {e.strerror or e}",
                                  f"{candidate.name}: unreadable"))
            bad = True
            continue
        try:
            value = parse(candidate, data)
        except error as e:
            try:
                aside = quarantine(candidate).name
            except OSError as q:
                aside = f"(cannot rename it aside: {q.strerror or q})"
            notices.append(notice(logging.ERROR, f"{e}; file kept aside as {aside}",
                                  f"{candidate.name} bad: {_where(e)}"))
            bad = True
            continue
        if candidate is backup:
            # Missing: a crash between the two renames of `write_state`, or a hand.
            notices.append(notice(logging.ERROR if bad else logging.WARNING,
                                  f"{path} {'is bad' if bad else 'is missing'}: "
                                  f"loaded the backup {backup.name}",
                                  f"{path.name}: loaded backup"))
            try:
                write_state(path, data, keep_backup=False)
            except StateWriteError as e:
                notices.append(notice(logging.ERROR, str(e), f"{path.name}: cannot restore"))
        return value, notices
    if bad:
        notices.append(notice(logging.ERROR, f"{path}: no good copy left: using defaults",
                              f"{path.name}: using defaults"))
    return None, notices


def _where(e: Exception) -> str:
    """The line part of a loader error, for a short message: 'line 12'."""
    head = str(e).split(": ", 1)[0]
    _, _, line = head.rpartition(":")
    return f"line {line}" if line.isdigit() else "unreadable"
