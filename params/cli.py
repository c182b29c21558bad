"""`corral params`: the parameter reference, generated from the declarations."""

from __future__ import annotations

import argparse

from params.catalog import reference_markdown


def main(argv: list[str]) -> int:
    argparse.ArgumentParser(prog="corral params", description=__doc__).parse_args(argv)
    print(reference_markdown(), end="")
    return 0
