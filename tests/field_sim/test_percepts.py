"""The simulator's percepts, made without their constructors, are the constructors' own."""

from __future__ import annotations

import dataclasses

from bus import codec
from bus.messages import BallPercept, Percept, RobotReport
from field_sim.percepts import SIMULATOR_NAME, made, true_percept
from field_sim.scenarios import load_scenario
from field_sim.world import FieldSimulator


def test_a_true_percept_equals_the_one_its_constructor_makes() -> None:
    opponents = (RobotReport("defend-1", 1.0, 2.0, 0.5),)
    view = true_percept(
        robot="attack-1",
        pose=(10.0, -20.0, 0.25),
        ball=(100.0, 200.0, 3.0, -4.0),
        holding_ball=True,
        opponents=opponents,
        tick=7,
        trial=2,
        time=0.7,
        playing=False,
    )
    expected = Percept(
        sender=SIMULATOR_NAME,
        time=0.7,
        tick=7,
        trial=2,
        robot="attack-1",
        pose=(10.0, -20.0, 0.25),
        ball=BallPercept(100.0, 200.0, 3.0, -4.0, seen=True),
        holding_ball=True,
        opponents=opponents,
        playing=False,
    )
    assert view == expected and hash(view) == hash(expected)
    assert codec.encode(view) == codec.encode(expected)
    # Every field is there, as the constructor would store it: none left to a default.
    for made_one, built in ((view, expected), (view.ball, expected.ball)):
        assert list(vars(made_one)) == [f.name for f in dataclasses.fields(built)]
        assert vars(made_one) == vars(built)


def test_a_made_record_is_as_frozen_as_a_built_one() -> None:
    report = made(RobotReport, {"name": "defend-2", "x": 1.0, "y": 2.0, "theta": 3.0})
    assert report == RobotReport("defend-2", 1.0, 2.0, 3.0)
    try:
        report.x = 5.0  # type: ignore[misc]
    except dataclasses.FrozenInstanceError:
        pass
    else:
        raise AssertionError("a made record took a new value")


def test_the_world_reports_every_opponent_as_the_constructor_would() -> None:
    world = FieldSimulator()
    world.reset(load_scenario("3"), seed=0)
    view = world.percept("attack-1")
    for report in view.opponents:
        assert report == RobotReport(report.name, report.x, report.y, report.theta)
        assert list(vars(report)) == [f.name for f in dataclasses.fields(RobotReport)]
