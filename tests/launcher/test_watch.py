"""The live view: its state folded from the bus (sans-I/O), and the page in a real headless
Chromium against a running in-memory match (the real simulator process and robot brains)."""

from __future__ import annotations

import asyncio
import json
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from agents.process import RobotProcess
from agents.spec import RobotSpec
from bus.keys import MatchKeys
from bus.memory import MemoryBus
from bus.messages import (
    Abort,
    CaseAssigned,
    CoordinatorElected,
    RoleAssignment,
    SimStatus,
    TrialControl,
    TrialRecorded,
    WorldFrame,
)
from bus.timeline import TimelineEntry
from field_sim.process import SimSettings, SimulatorProcess
from field_sim.scenarios import load_scenario
from field_sim.world import FieldSimulator
from launcher.inprocess import brain_factory
from launcher.live import LiveState, follow
from launcher.watch import WatchServer, http_address
from tests.support.browser import CHROMIUM, Browser

K = MatchKeys("w")
ROBOTS = ("attack-1", "attack-2", "defend-1", "defend-2")


def frame(tick: int, trial: int = 1) -> WorldFrame:
    return WorldFrame(
        "field_sim", tick / 10, tick, trial, ROBOTS,
        (650.0, 0.0, 0.0, 650.0, -900.0, 0.5, 1650.0, 0.0, 3.14, 2450.0, 0.0, 3.14),
        (1000.0, 0.0), None, True,
    )  # fmt: skip


def test_the_live_state_folds_frames_coordination_faults_and_trials() -> None:
    state = LiveState("w")
    state.on_control(TrialControl("referee", 0.0, "reset", 1, number=0))
    state.on_frame(frame(12))
    state.on_coordination(CoordinatorElected("attack-1", 1.2, 3, "attack-1", "attack-2"))
    state.on_coordination(
        CaseAssigned(
            "attack-2",
            1.2,
            3,
            "attack-1",
            "pass-x",
            (1000.0, 0.0),
            (
                RoleAssignment("attack-1", 0, 800.4, 0.0),
                RoleAssignment("attack-2", 1, 1300.0, 900.0),
            ),
        )
    )
    # An older epoch's abort is fenced off; the status says a robot missed its command.
    state.on_coordination(Abort("attack-1", 1.3, 2, "attack-1", robot="attack-1", reason="old"))
    state.on_status(SimStatus("field_sim", 1.3, 13, 1, True, "lockstep", ROBOTS, ("defend-2",)))
    state.on_timeline(
        TimelineEntry("process", "attack-2", time=1.4, data={"event": "kill", "planned": True})
    )
    state.on_liveliness(K, "cbrsoccer/w/team/attack/alive/2/9-x", True)
    state.on_liveliness(K, "cbrsoccer/w/team/attack/alive/2/9-x", False)
    state.on_trial(TrialRecorded("referee", 4.0, 1, "r", "3", "cbr", 0, "goal"))
    snap = state.snapshot()
    assert (snap["trial"], snap["number"], snap["tick"], snap["time"]) == (1, 0, 12, 1.2)
    assert snap["robots"]["attack-2"]["x"] == 650 and snap["robots"]["attack-2"]["theta"] == 0.5
    assert snap["robots"]["attack-2"]["present"] is False
    assert (snap["epoch"], snap["coordinator"]) == ([3, "attack-1"], "attack-2")
    assert snap["case"] == {
        "id": "pass-x", "ball": [1000.0, 0.0],
        "roles": {"attack-1": [0, 800, 0], "attack-2": [1, 1300, 900]},
    }  # fmt: skip
    assert [f["text"] for f in snap["faults"]] == [
        "attack-2 left the bus (its token is gone)",
        "kill attack-2",
        "defend-2 missed its command for tick 12",
    ]
    assert [e["text"] for e in snap["events"]] == ["epoch 3: attack-2 coordinates"]
    assert snap["outcome"] == {"trial": 0, "outcome": "goal", "time": 4.0}
    assert snap["scoreboard"] == {
        "run": "r", "trials": 1, "outcomes": {"goal": 1}, "to_goal_pct": 100.0
    }  # fmt: skip


@pytest.mark.parametrize(
    ("text", "expected"),
    [("127.0.0.1:8080", ("127.0.0.1", 8080)), ("[::1]:0", ("::1", 0))],
    ids=["ipv4", "ipv6-any-port"],
)
def test_the_http_address_is_host_and_port(text: str, expected: tuple[str, int]) -> None:
    assert http_address(text) == expected


async def _in_memory_match(
    start: asyncio.Event | None = None, settings: SimSettings | None = None
) -> AsyncIterator[tuple[WatchServer, asyncio.Event]]:
    """A match on the in-memory bus, the watch following it; it plays from the start, or
    once `start` is set."""
    bus = MemoryBus()
    loop = asyncio.get_running_loop()
    # Scenario 1: its trial lasts long enough to see a case in play (one of scenario 3 may
    # be over, as the paper's trials are, within a few seconds).
    settings = settings or SimSettings(step_timeout=1.0, autostart=load_scenario("1"), seed=3)
    sim = SimulatorProcess(bus.transport("sim"), K, FieldSimulator(), settings)
    make = brain_factory("cbr")
    for name in ROBOTS:
        team, number = name.split("-")
        role = "attacker" if team == "attack" else ("goalie" if name == "defend-2" else "defender")
        spec = RobotSpec(int(number), team, role, match=K.match)  # type: ignore[arg-type]
        RobotProcess(spec, make(name), bus.transport(name), f"1-{name}", loop=loop).start()
    state = LiveState(K.match)
    follow(bus.transport("watch"), K, state)
    server = WatchServer(state, "127.0.0.1", 0)
    await server.start()
    stop = asyncio.Event()

    async def play() -> None:
        if start is not None:
            await start.wait()
        await sim.run(stop)

    task = asyncio.ensure_future(play())
    try:
        yield server, stop
    finally:
        stop.set()
        if start is not None:
            start.set()
        await asyncio.wait_for(task, 10)
        await server.close()


@pytest.fixture
async def match() -> AsyncIterator[WatchServer]:
    async for server, _ in _in_memory_match():
        yield server


@pytest.mark.timeout(60)
async def test_the_state_and_the_event_stream_serve_the_running_match(match: WatchServer) -> None:
    async with aiohttp.ClientSession() as http:
        async with http.get(match.url + "events") as stream:
            assert stream.headers["Content-Type"] == "text/event-stream"
            seen: list[dict[str, Any]] = []
            async for line in stream.content:
                if line.startswith(b"data: "):
                    seen.append(json.loads(line[6:]))
                    if seen[-1]["tick"] >= 20 and len(seen[-1]["robots"]) == 4:
                        break
        async with http.get(match.url + "state") as answer:
            state = await answer.json()
    assert sorted(state["robots"]) == list(ROBOTS)
    assert state["tick"] >= seen[-1]["tick"] >= 20
    assert state["robots"]["attack-1"]["state"] in ("INITIAL", "ADAPT", "EXECUTE", "WAIT_END")
    assert state["epoch"] is not None and state["coordinator"] in ("attack-1", "attack-2")


@pytest.fixture
async def paced_match() -> AsyncIterator[tuple[WatchServer, asyncio.Event]]:
    """The match above, on the wall clock at 5x real time (the page is pushed 20 states a
    second: a case in play for a second of the match is on several of them; in lockstep a
    whole trial can pass between two), and held until the test says start."""
    start = asyncio.Event()
    settings = SimSettings(
        clock="realtime", period=0.02, autostart=load_scenario("1"), seed=3, step_timeout=1.0
    )
    async for server, _ in _in_memory_match(start, settings):
        yield server, start


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium (apt-get install chromium)")
@pytest.mark.timeout(120)
async def test_the_page_in_a_real_browser_shows_the_robots_and_the_state(
    paced_match: tuple[WatchServer, asyncio.Event], tmp_path: Path
) -> None:
    match, start = paced_match
    async with Browser(match.url, size=(1400, 860)) as page:
        # The page is connected before the match begins: it sees the whole trial.
        await page.until("document.getElementById('connection').textContent === 'live'", 30)
        start.set()
        # The robots are drawn, the clock has moved past tick 20, a case is in play.
        await page.until(
            "document.querySelectorAll('#robots g.robot').length === 4"
            " && Number(document.body.dataset.tick) > 20"
            " && document.getElementById('case').textContent !== 'none'",
            timeout=60,
        )
        drawn = await page.evaluate(
            "[...document.querySelectorAll('#robots g.robot')].map(g => g.dataset.robot).sort()"
        )
        rows = await page.evaluate(
            "[...document.querySelectorAll('#robots-table tbody tr')].map(r =>"
            " [r.dataset.robot, r.cells[1].textContent])"
        )
        coordinator = await page.evaluate("document.getElementById('coordinator').textContent")
        ball = await page.evaluate("document.getElementById('ball') !== null")
        dom = await page.evaluate("document.documentElement.outerHTML")
        shot = await page.screenshot(tmp_path / "live.png")
    assert drawn == list(ROBOTS)
    states = dict(rows)
    assert sorted(states) == list(ROBOTS)
    assert states["attack-1"] in ("INITIAL", "ADAPT", "EXECUTE", "WAIT_END")
    assert states["defend-1"] == "DEFENDER" and states["defend-2"] == "GOALIE"
    assert coordinator in ("attack-1", "attack-2")
    assert ball
    assert 'id="region-goalie"' in dom
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert shot.stat().st_size > 20_000


@pytest.mark.integration
@pytest.mark.timeout(90)
def test_the_watch_command_follows_a_real_match_over_zenoh(tmp_path: Path) -> None:
    import urllib.request

    from tests.support.processes import PYTHON, Services

    services = Services(tmp_path)
    try:
        _, endpoint = services.router()
        sim = services.start(
            "sim",
            [PYTHON, "-m", "field_sim", "--router", endpoint, "--match", "w", "--scenario", "3"],
        )
        sim.wait_for("^sim ready")
        watch = services.start(
            "watch",
            [PYTHON, "-m", "launcher", "watch", "--router", endpoint, "--match", "w",
             "--http", "127.0.0.1:0"],
        )  # fmt: skip
        found = watch.wait_for(r"^watch: (http://127\.0\.0\.1:\d+/) \(match w on ")
        url = found[1]
        with urllib.request.urlopen(url + "events", timeout=30) as stream:
            for raw in stream:
                if raw.startswith(b"data: "):
                    state = json.loads(raw[6:])
                    if state["tick"] >= 5 and len(state["robots"]) == 4:
                        break
        assert sorted(state["robots"]) == list(ROBOTS)
        # Nobody commands the robots: they stand where scenario 3 puts them.
        attacker = state["robots"]["attack-1"]
        assert (attacker["x"], attacker["y"], state["ball"]) == (650, 0, [1000, 0])
        with urllib.request.urlopen(url, timeout=10) as answer:
            page = answer.read().decode()
        assert '<svg id="field"' in page and '"match": "w"' in page
        assert watch.stop() == 0
    finally:
        services.close()
