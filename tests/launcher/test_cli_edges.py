"""The `cbrsoccer` front door's edges: `--version`, and a reader that closes the pipe."""

from __future__ import annotations

import subprocess
from importlib.metadata import version
from pathlib import Path

import pytest

from launcher.cli import BROKEN_PIPE_STATUS
from referee.store import Store
from tests.support.processes import PYTHON, REPO


def test_version_prints_the_package_version() -> None:
    result = subprocess.run(
        [PYTHON, "-m", "launcher", "--version"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
    )
    assert (result.returncode, result.stdout, result.stderr) == (
        0,
        f"cbrsoccer {version('cbrsoccer')}\n",
        "",
    )


@pytest.mark.parametrize(
    ("args", "status"),
    [
        (["demo"], BROKEN_PIPE_STATUS),
        (["demo", "--top", "1"], BROKEN_PIPE_STATUS),
        (["scoreboard", "--db", "{db}", "--json"], BROKEN_PIPE_STATUS),
        (["scoreboard", "--db", "{db}"], BROKEN_PIPE_STATUS),
        (["cases", "dump"], BROKEN_PIPE_STATUS),
        # argparse writes these itself and ignores a failed write: quiet, and 0.
        (["--version"], 0),
        (["--help"], 0),
    ],
    ids=["demo", "demo-top", "scoreboard-json", "scoreboard-text", "cases-dump", "version", "help"],
)
def test_a_closed_pipe_ends_the_command_quietly(
    tmp_path: Path, args: list[str], status: int
) -> None:
    db = tmp_path / "empty.db"
    Store.open(db).close()
    command = [PYTHON, "-m", "launcher", *(arg.format(db=db) for arg in args)]
    # The reader is gone before the command writes a byte (it is still importing), so the
    # first write meets a closed pipe whatever the output's size: `| head -0` at its fastest.
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=REPO)
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()
    stderr = process.stderr.read()
    process.stderr.close()
    assert (process.wait(timeout=60), stderr) == (status, b"")


@pytest.mark.parametrize(
    ("argv", "imported"),
    [
        (["--help"], []),
        (["scoreboard", "--help"], ["launcher.scoreboard_cli"]),
        (["cases", "--help"], ["launcher.cases_cli"]),
    ],
    ids=["front-door", "scoreboard", "cases"],
)
def test_a_command_imports_its_own_module_and_no_other_commands(
    argv: list[str], imported: list[str]
) -> None:
    # Every process of a match starts through the front door: it must not pay for the
    # transport, the case engine and the simulator when it is the scoreboard.
    probe = (
        "import contextlib, io, sys\n"
        "from launcher.cli import COMMANDS, main\n"
        f"with contextlib.redirect_stdout(io.StringIO()): main({argv!r})\n"
        "print(sorted(m for _, m, _ in COMMANDS if m in sys.modules))\n"
    )
    result = subprocess.run(
        [PYTHON, "-c", probe], capture_output=True, text=True, cwd=REPO, timeout=60
    )
    assert (result.returncode, result.stdout) == (0, f"{sorted(imported)!r}\n")
