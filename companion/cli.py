"""`corral`: the one command-line entry point.

Sub-commands are found by name in `COMMANDS` and imported only when run, so the
onboard service never loads the simulator unless it is asked to run on one.
"""

from __future__ import annotations

import argparse
import importlib
import sys

COMMANDS: dict[str, tuple[str, str]] = {
    "sim": ("sim.cli", "SITL: N simulated boats, each a MAVLink vehicle"),
    "run": ("companion.service", "the onboard companion service"),
    "params": ("params.cli", "print the parameter reference as Markdown"),
    "bench": ("sim.bench", "run the benchmark table"),
    "demo": ("mission.demo", "fly a simulated boat through a mission over MAVLink"),
    "vision": ("sim.vision_cli", "build the vision scale table from simulated frames"),
    "dock": ("sim.docking_cli", "train the docking learner; reset its Q table"),
    "experiment": ("sim.experiment_cli", "the paper's experiments: the docking grid"),
    "station": ("mission.station.cli", "the monitoring station: plan, deploy, watch a fleet"),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="corral", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (_module, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        parser.parse_args(argv)  # prints usage or the error, and exits
        return 2
    module = importlib.import_module(COMMANDS[argv[0]][0])
    return int(module.main(argv[1:]) or 0)


if __name__ == "__main__":
    sys.exit(main())
