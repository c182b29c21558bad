"""Builds the committed `corral.py` from `corral.xml` with pymavlink's own generator.

mavgen resolves `<include>common.xml</include>` beside the including file, so the build
copies `corral.xml` next to the `common.xml` (and what it includes) that ships inside the
installed pymavlink, and never keeps a copy of those in this repository.

    python -m mission.dialect.build      # rewrite mission/dialect/corral.py
"""

from __future__ import annotations

import contextlib
import io
import shutil
import sys
import tempfile
from pathlib import Path

import pymavlink
from pymavlink.generator import mavgen

DIALECT_DIR = Path(__file__).resolve().parent
XML_PATH = DIALECT_DIR / "corral.xml"
MODULE_PATH = DIALECT_DIR / "corral.py"
PYMAVLINK_XML_DIR = Path(pymavlink.__file__).resolve().parent / "dialects" / "v20"
INCLUDED_XML = ("common.xml", "standard.xml", "minimal.xml")  # common's include chain


def generate_python(out_dir: Path, xml_path: Path = XML_PATH) -> Path:
    """Generate the MAVLink 2 Python module into `out_dir`; returns its path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp)
        shutil.copyfile(xml_path, src / XML_PATH.name)
        for name in INCLUDED_XML:
            shutil.copyfile(PYMAVLINK_XML_DIR / name, src / name)
        out = out_dir / MODULE_PATH.name
        # Validated against mavschema.xsd with its strict SI unit list (lxml is a pymavlink
        # dependency), so a misspelt attribute or unit fails the build, not a GCS later.
        opts = mavgen.Opts(str(out), wire_protocol="2.0", language="Python3",
                           validate=True, strict_units=True)
        log = io.StringIO()
        try:
            with contextlib.redirect_stdout(log):  # mavgen narrates every step on stdout
                ok = mavgen.mavgen(opts, [str(src / XML_PATH.name)])
        except SystemExit:  # how mavgen reports an XML that fails its schema
            ok = False
        if not ok or not out.exists():
            raise RuntimeError(f"mavgen failed on {XML_PATH.name}:\n{log.getvalue()}")
    return out


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copyfile(generate_python(Path(tmp)), MODULE_PATH)
    print(f"wrote {MODULE_PATH}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
