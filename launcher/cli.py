"""The `cbrsoccer` command: a thin front door over each package's own command module.

Each command lives in the package that owns it and exposes `configure(parser)` and
`run(args) -> int`; this module only wires them into one argparse tree and turns the
packages' errors into one clear line with exit status 2. A reader that goes away
(`cbrsoccer scoreboard --json | head`) ends any command quietly with status 141, as a
process killed by SIGPIPE would.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import NoReturn

from bus.command import DefaultsFormatter

# (command, module, help). Modules keep heavy imports inside run() so `--help` is quick.
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("cases", "launcher.cases_cli", "see, check, query and draw the case base"),
    ("demo", "cbr.demo", "retrieve cases for a few sample problems and explain the choice"),
    ("router", "bus.router", "run a Zenoh router for the local launcher"),
    ("certs", "launcher.certs", "a CA and a certificate per service, for a secured match"),
    ("sim", "field_sim.cli", "run the field simulator process over Zenoh"),
    ("robot", "agents.cli", "run one robot: its brain over Zenoh"),
    ("scoreboard", "launcher.scoreboard_cli", "the referee's scoreboard over a database"),
    ("referee", "referee.referee_cli", "run the trials of a run over Zenoh and record them"),
    ("run", "launcher.run", "a match: router, simulator, referee and robots as processes"),
    ("experiment", "launcher.experiment", "the paper's experiment in process, on all cores"),
    ("timeline", "launcher.timeline", "a run's story: its timeline, one line per entry"),
    ("trace", "launcher.trace_cli", "a recorded trial's trace: poses, cases, states, events"),
    ("replay", "launcher.replay", "a recorded trial as a picture, a strip or an animated GIF"),
    ("watch", "launcher.watch", "a live view of a running match in the browser"),
    ("chaos", "launcher.chaos_cli", "the chaos suite: fault plans on real runs, checked"),
)
# The services that can apply a fault plan themselves (`--chaos PLAN`): message faults in
# their transport, noise in the simulator's percepts (launcher.service_hooks).
CHAOS_SERVICES = frozenset({"sim", "robot", "referee"})


# 128 + SIGPIPE: what a shell reports for a writer whose reader closed the pipe.
BROKEN_PIPE_STATUS = 141


class UsageError(Exception):
    """A bad flag or argument; main() prints it on one line and exits 2."""


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args: object, **kwargs: object) -> None:
        # Every command's help says its defaults, subcommands' too (they are _Parsers).
        kwargs.setdefault("formatter_class", DefaultsFormatter)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """Every command's parser; with `only`, just that command's module is imported and its
    parser filled in (the others keep their one line of help, all the front door's own
    `--help` shows): a service or a command starts without importing every package."""
    parser = _Parser(prog="cbrsoccer", description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, module_name, help_text in COMMANDS:
        command = sub.add_parser(name, help=help_text, description=help_text)
        if only is not None and name != only:
            continue
        module = importlib.import_module(module_name)
        module.configure(command)
        if name in CHAOS_SERVICES:
            command.add_argument(
                "--chaos",
                metavar="PLAN",
                help="apply a fault plan's message faults (and, in the simulator, its noise)",
            )
        command.set_defaults(_module=module)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        status = _dispatch(argv)
        # Inside the try: a closed pipe often shows only when the last buffer is written.
        sys.stdout.flush()
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        _silence_stdout()
        return BROKEN_PIPE_STATUS
    return status


def _dispatch(argv: Sequence[str] | None) -> int:
    words = list(sys.argv[1:] if argv is None else argv)
    # The command is the first word that is not an option (the front door's own are flags).
    chosen = next((w for w in words if not w.startswith("-")), "")
    parser = build_parser(chosen)
    try:
        args = parser.parse_args(words)
    except UsageError as error:
        print(error, file=sys.stderr)
        return 2
    except SystemExit as done:
        # --help and --version have printed; their output goes through the flush in main.
        return done.code if isinstance(done.code, int) else 0
    if args.command not in CHAOS_SERVICES or getattr(args, "chaos", None) is None:
        # `run` and `chaos` take a plan for the match they launch, not hooks of their own.
        status: int = args._module.run(args)
        return status
    from chaos.errors import ChaosError
    from launcher.service_hooks import chaos_hooks

    try:
        hooks = chaos_hooks(args.chaos, _process_name(args), getattr(args, "incarnation", ""))
    except ChaosError as error:
        print(f"cbrsoccer {args.command}: {error}", file=sys.stderr)
        return 2
    code: int = args._module.run(args, hooks=hooks)
    return code


def _process_name(args: argparse.Namespace) -> str:
    """The name a fault plan knows the service by: `sim`, `referee`, or the robot's."""
    if args.command == "robot":
        return f"{args.team}-{args.id}"
    return str(args.command)


def package_version() -> str:
    """The installed cbrsoccer distribution's version (`unknown` when run from a bare tree)."""
    try:
        return version("cbrsoccer")
    except PackageNotFoundError:
        return "unknown"


def _silence_stdout() -> None:
    # What is still buffered for the closed pipe would raise again when Python flushes
    # stdout at exit, with a traceback: point the descriptor at /dev/null instead.
    try:
        descriptor = sys.stdout.fileno()
    except (OSError, ValueError):
        return  # not a file (a test's capture): nothing of it reaches the pipe
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, descriptor)
    finally:
        os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
