"""`corral params`: the parameter reference, generated from the declarations."""

from __future__ import annotations

import argparse

from params.catalog import metadata_json, reference_markdown


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="corral params", description=__doc__)
    p.add_argument("--json", action="store_true",
                   help="MAVLink component-metadata parameter JSON instead of Markdown")
    args = p.parse_args(argv)
    print(metadata_json() if args.json else reference_markdown(), end="")
    return 0
