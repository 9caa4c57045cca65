"""The `cbrsoccer` command: a thin front door over each package's own command module.

Each command lives in the package that owns it and exposes `configure(parser)` and
`run(args) -> int`; this module only wires them into one argparse tree and turns the
packages' errors into one clear line with exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from typing import NoReturn

# (command, module, help). Modules keep heavy imports inside run() so `--help` is quick.
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("cases", "cbr.cli", "see, check and query the case base"),
    ("demo", "cbr.demo", "retrieve cases for a few sample problems and explain the choice"),
    ("router", "bus.router", "run a Zenoh router for the local launcher"),
    ("sim", "field_sim.cli", "run the field simulator process over Zenoh"),
    ("robot", "agents.cli", "run one robot: its brain over Zenoh"),
    ("scoreboard", "referee.cli", "the referee's scoreboard over a database"),
    ("referee", "referee.referee_cli", "run the trials of a run over Zenoh and record them"),
    ("run", "launcher.run", "a match: router, simulator, referee and robots as processes"),
    ("experiment", "launcher.experiment", "the paper's experiment in process, on all cores"),
)


class UsageError(Exception):
    """A bad flag or argument; main() prints it on one line and exits 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cbrsoccer", description=__doc__.splitlines()[0] if __doc__ else None)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, module_name, help_text in COMMANDS:
        module = importlib.import_module(module_name)
        command = sub.add_parser(name, help=help_text, description=help_text)
        module.configure(command)
        command.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except UsageError as error:
        print(error, file=sys.stderr)
        return 2
    try:
        status: int = args._module.run(args)
    except KeyboardInterrupt:
        return 130
    return status


if __name__ == "__main__":
    sys.exit(main())
