"""World profiles: the packaged ones, inheritance, what a run stores, every validation line."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from field_sim import geometry
from field_sim.profile import (
    ProfileError,
    default_profile,
    load_profile,
    packaged_names,
    profile_reference,
    resume_problem,
)
from field_sim.world import FieldSimulator

VARIANT = """\
name = "mine"
base = "paper"
[goalie]
stance = "front_edge"
[grab]
steal = 0.5
"""


def test_the_paper_profile_is_the_default_and_holds_the_papers_world() -> None:
    paper = default_profile()
    assert paper == load_profile() == load_profile("paper")
    assert paper.name == "paper" and paper.source == "paper"
    assert paper.trial.safety_limit == 300.0
    assert (paper.goalie.stance, paper.defender.reach) == ("goal_line", geometry.FIELD_HALF_X)
    assert (paper.grab.failure, paper.grab.steal) == (0.15, 0.3)
    assert paper.grab.hold_limit == geometry.BALL_HOLDING_LIMIT
    # The kick table the case base's trajectories are derived from, to the file's precision.
    for kind, spec in geometry.KICKS.items():
        got = paper.kick(kind)
        assert (got.distance, got.distance_sd, got.rmin, got.rmax) == (
            spec.distance, spec.distance_sd, spec.rmin, spec.rmax,
        )  # fmt: skip
        assert got.angle == pytest.approx(spec.angle, abs=1e-9)
        assert got.angle_sd == pytest.approx(spec.angle_sd, abs=1e-9)


@pytest.mark.parametrize("name", packaged_names(), ids=str)
def test_every_packaged_profile_loads_and_differs_from_the_paper(name: str) -> None:
    profile = load_profile(name)
    assert profile.name == name
    assert (profile.digest == default_profile().digest) == (name == "paper")


def test_a_variant_sets_only_what_differs_and_keeps_the_rest(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(VARIANT)
    mine = load_profile(str(path))
    paper = default_profile()
    assert (mine.name, mine.source) == ("mine", str(path.resolve()))
    assert mine.goalie.stance == "front_edge" and mine.goalie.line_depth == paper.goalie.line_depth
    assert mine.grab.steal == 0.5 and mine.grab.failure == paper.grab.failure
    assert (mine.defender, mine.trial, mine.kicks) == (paper.defender, paper.trial, paper.kicks)
    assert mine.digest != paper.digest


def test_what_a_run_stores_and_when_it_may_go_on(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(VARIANT)
    paper, mine = default_profile(), load_profile(str(path))
    stored = paper.stored()
    assert stored == {"name": "paper", "digest": paper.digest, "values": paper.values()}
    assert len(paper.digest) == 12 and paper.values()["goalie"]["stance"] == "goal_line"
    assert resume_problem({"profile": stored}, paper, "r") is None
    assert resume_problem({"profile": stored}, mine, "r") == (
        f"run 'r' was recorded under profile 'paper' ({paper.digest}), not 'mine' "
        f"({mine.digest}) (choose another --run name)"
    )
    assert resume_problem({}, paper, "old") == (
        "run 'old' was recorded without a world profile, not under 'paper' "
        "(choose another --run name)"
    )


def test_a_profile_is_found_by_other_processes(tmp_path: Path) -> None:
    assert profile_reference(None) == "paper"
    assert profile_reference("paper") == "paper"
    assert profile_reference(str(tmp_path / "x.toml")) == str((tmp_path / "x.toml").resolve())


def test_the_simulator_plays_the_profiles_world(tmp_path: Path) -> None:
    path = tmp_path / "slow.toml"
    path.write_text('name = "slow"\nbase = "paper"\n[speeds]\nforward = 150.0\nwith_ball = 100.0\n')
    slow = FieldSimulator(profile=load_profile(str(path)))
    assert slow.profile.speeds.forward == 150.0
    assert FieldSimulator().profile == default_profile()


def replaced(old: str, new: str) -> str:
    text = (Path(__file__).parents[2] / "field_sim" / "profiles" / "paper.toml").read_text()
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("name = [", "not valid TOML (Invalid value (at end of document))"),
        ('name = "x"\ncolour = 1\n', "unknown field 'colour' (expected name, description, base, trial, goalie, defender, speeds, grab, ball, kicks)"),
        ('name = ""\nbase = "paper"\n', "field 'name' must be a non-empty string"),
        ('name = "x"\nbase = "paper"\ndescription = 3\n', "field 'description' must be a string"),
        ('name = "x"\nbase = 3\n', "field 'base' must be a profile name or file"),
        ('name = "x"\n', "missing field 'trial'"),
        (replaced("safety_limit = 300.0\n", ""), "missing field 'trial.safety_limit'"),
        (replaced("safety_limit = 300.0", "safety_limit = 0.5"), "field 'trial.safety_limit' must be between 1 and 86400, got 0.5"),
        (replaced("safety_limit = 300.0", 'safety_limit = "long"'), "field 'trial.safety_limit' must be a number, got a string"),
        (replaced("safety_limit = 300.0", "safety_limit = nan"), "field 'trial.safety_limit' must be finite, got nan"),
        (replaced('possession = "window"', 'possession = "touches"'), "field 'trial.possession' must be one of window, turnover, got 'touches'"),
        (replaced('stance = "goal_line"', 'stance = "diving"'), "field 'goalie.stance' must be one of front_edge, goal_line, got 'diving'"),
        (replaced('clear = "wide"', 'clear = "anywhere"'), "field 'defender.clear' must be one of upfield, wide, side_line, got 'anywhere'"),
        (replaced('stance = "nearest"', 'stance = 1'), "field 'defender.stance' must be one of nearest, goal_side, got 1"),
        (replaced('clear_length = "half"', 'clear_length = "long"'), "field 'defender.clear_length' must be one of forward, half, zone, got 'long'"),
        (replaced('pressed = "same"', 'pressed = "out"'), "field 'defender.pressed' must be one of same, upfield, wide, side_line, got 'out'"),
        (replaced("press_distance = 400.0", "press_distance = -1.0"), "field 'defender.press_distance' must be between 0 and 10000, got -1"),
        (replaced("steal = 0.3", "steal = 1.5"), "field 'grab.steal' must be between 0 and 1, got 1.5"),
        (replaced("steal = 0.3", "steal = true"), "field 'grab.steal' must be a number, got a boolean"),
        (replaced("[grab]", "[grab]\ngrip = 2"), "unknown field 'grab.grip' (expected failure, steal, retry, hold_limit)"),
        (replaced("with_ball = 200.0", "with_ball = 400.0"), "field 'speeds.with_ball' (400) must not exceed the fastest walk without the ball (300)"),
        (replaced("[ball]\n", "ball = 3\n[nothing]\n"), "unknown field 'nothing' (expected name, description, base, trial, goalie, defender, speeds, grab, ball, kicks)"),
        (replaced("deceleration = 1800.0", ""), "missing field 'ball.deceleration'"),
        (replaced("[kicks.pass]", "[kicks.lob]\nangle = 0\n[kicks.pass]"), "unknown field 'kicks.lob' (expected forward, left, right, pass)"),
        (replaced("rmax = 300.0", "rmax = 50.0"), "field 'kicks.pass.rmax' (50) must be at least rmin (100)"),
        (replaced("distance = 1800.0\n", ""), "missing field 'kicks.forward.distance'"),
        (replaced("angle = 90.0", "angle = 200.0"), "field 'kicks.left.angle' must be between -180 and 180, got 200"),
    ],
    ids=["toml", "unknown-top", "empty-name", "description", "base-type", "no-base-missing-section",
         "missing-field", "too-short", "not-a-number", "nan", "possession-rule", "goalie-stance",
         "clearing", "defender-stance", "clear-length", "pressed", "press-distance", "probability", "boolean", "unknown-field", "with-ball",
         "unknown-section", "missing-ball", "unknown-kick", "rmax-below-rmin", "missing-kick-field",
         "kick-angle"],
)  # fmt: skip
def test_a_bad_profile_is_one_line_naming_the_file_and_the_field(
    tmp_path: Path, text: str, message: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ProfileError) as error:
        load_profile(str(path))
    assert str(error.value) == f"{path}: {message}"


def test_files_that_cannot_be_read_say_so(tmp_path: Path) -> None:
    known = ", ".join(packaged_names())
    missing = tmp_path / "nope.toml"
    with pytest.raises(ProfileError) as error:
        load_profile(str(missing))
    assert (
        str(error.value) == f"{missing}: no such profile file (the packaged profiles are {known})"
    )
    with pytest.raises(ProfileError) as error:
        load_profile(str(tmp_path))
    assert str(error.value) == f"{tmp_path}: cannot read the file (Is a directory)"


def test_a_base_that_names_itself_is_a_cycle(tmp_path: Path) -> None:
    path = tmp_path / "loop.toml"
    path.write_text('name = "loop"\nbase = "loop.toml"\n')
    with pytest.raises(ProfileError) as error:
        load_profile(str(path))
    source = str(path.resolve())
    assert str(error.value) == (f"{source}: field 'base' makes a cycle ({source} -> {source})")


def test_angles_are_degrees_in_the_file_and_radians_inside(tmp_path: Path) -> None:
    path = tmp_path / "wide.toml"
    path.write_text('name = "w"\nbase = "paper"\n[kicks.forward]\nangle_sd = 6.0\n')
    assert load_profile(str(path)).kick("forward").angle_sd == pytest.approx(math.radians(6.0))


def test_the_clearing_options_at_their_neutral_values_keep_the_old_digest() -> None:
    # Runs recorded before the defender's clear_length and pressed options existed played
    # "forward" and "same": they may go on under `clear-forward`, `paper` before "half".
    paper = default_profile()
    forward = replace(paper, defender=replace(paper.defender, clear_length="forward"))
    assert "clear_length" not in forward.values()["defender"]
    assert "pressed" not in paper.values()["defender"]
    assert paper.values()["defender"]["clear_length"] == "half"
    assert forward.digest != paper.digest
