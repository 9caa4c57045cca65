"""`cbrsoccer router` as a real process."""

from __future__ import annotations

import asyncio
import re
import signal
import socket
import subprocess
from pathlib import Path

import pytest

from bus.keys import MatchKeys
from bus.zenoh_transport import ZenohTransport
from tests.support.processes import PYTHON, REPO, Services, free_endpoint

pytestmark = pytest.mark.integration


def run_router(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [PYTHON, "-m", "launcher", "router", *args],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=30,
    )


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["sigterm", "sigint"])
async def test_it_serves_until_signalled_then_exits_cleanly(
    services: Services, signum: int
) -> None:
    endpoint = free_endpoint()
    router = services.start(
        "router", [PYTHON, "-m", "launcher", "router", "--listen", endpoint, "--insecure"]
    )
    assert router.wait_for("^router listening on ").group(0) == "router listening on "
    assert router.lines == [f"router listening on {endpoint}"]
    # It really routes: a client can connect once the line is out.
    client = ZenohTransport.open(endpoint)
    client.declare_liveliness(MatchKeys("r").alive("attack", 1, "x"))
    client.close()
    router.signal(signum)
    assert router.wait() == 0
    assert router.stderr() == (
        f"router: --insecure: any client that reaches {endpoint} may connect and say anything\n"
    )


async def test_zenoh_runs_on_one_pool_of_two_threads(
    services: Services, monkeypatch: pytest.MonkeyPatch
) -> None:
    # bus.zenoh_transport.ROUTER_RUNTIME: no threads of their own for reading (rx-*), writing
    # (tx-*) or accepting (acc-*), as Zenoh's default has; the workers (app-*) do it all.
    monkeypatch.delenv("ZENOH_RUNTIME", raising=False)
    endpoint = free_endpoint()
    router = services.start(
        "router", [PYTHON, "-m", "launcher", "router", "--listen", endpoint, "--insecure"]
    )
    router.wait_for("^router listening on ")
    client = ZenohTransport.open(endpoint)
    heard: asyncio.Queue[bool] = asyncio.Queue()
    loop = asyncio.get_running_loop()
    keys = MatchKeys("r")
    client.subscribe_liveliness(
        keys.alive_all(), lambda _key, alive: loop.call_soon_threadsafe(heard.put_nowait, alive)
    )
    client.declare_liveliness(keys.alive("attack", 1, "x"))
    # The token went to the router and back: it accepted, read and wrote.
    assert await asyncio.wait_for(heard.get(), 10.0)
    tasks = Path(f"/proc/{router.pid}/task")
    names = [(task / "comm").read_text().strip() for task in tasks.iterdir()]
    client.close()
    pools = {name.rsplit("-", 1)[0] for name in names if re.fullmatch(r"(rx|tx|acc|app)-\d+", name)}
    assert pools == {"app"}, names
    # (Tokio names the threads it starts for blocking calls after their pool too.)
    assert {"app-0", "app-1"} <= set(names)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--listen", "nowhere"], "router: endpoint 'nowhere' is not <proto>/<host>:<port>"),
        (["--listen", "tcp/127.0.0.1:70000"],
         "router: endpoint 'tcp/127.0.0.1:70000' is not <proto>/<host>:<port>"),
        (["--bogus"], "cbrsoccer: unrecognized arguments: --bogus"),
    ],
    ids=["not-an-endpoint", "port-range", "unknown-flag"],
)  # fmt: skip
def test_bad_input_is_one_line_and_status_2(args: list[str], message: str) -> None:
    result = run_router(*args)
    assert (result.returncode, result.stdout, result.stderr) == (2, "", message + "\n")


def test_a_busy_port_is_one_line_and_status_2() -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        result = run_router("--listen", f"tcp/127.0.0.1:{port}", "--insecure")
    assert result.returncode == 2
    assert result.stdout == ""
    assert result.stderr.startswith(
        f"router: cannot listen on tcp/127.0.0.1:{port}: Can not create a new TCP listener"
    )
    assert result.stderr.count("\n") == 1
