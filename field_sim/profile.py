"""The world profile: every point the paper leaves open, as named parameters of one TOML file.

The paper fixes the rules of a trial (§6.1: it ends on a goal, an out or a goalie touch), the
opponents' behaviour in words (§6.1.1: each keeps to a home region; inside it, it goes to
the ball and clears it; outside, it stays on the region's boundary facing the ball) and the
outcome classes (§6.1.3). It leaves open where on its boundary the goalie stands, how far
the defender's region reaches and when it engages, where it clears to, how often a grab
fails or a held ball is stolen, how fast robots walk, how far and how precisely they kick,
how long a trial may run before it is called unfinished, and when two defender contacts are
one possession. A profile names each of them; `profiles/paper.toml` is the default, the
other files beside it are variants that say how robust the result is to each choice.

A profile file may start from another (`base = "paper"`) and set only what differs. Every
field is checked on load; a problem is one ProfileError line naming the file and the field.
This module is pure (standard library and `field_sim.geometry`), so the robots' brains and
the referee read the same profile as the simulator.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any, Final, Literal, TypeVar, get_args

from field_sim import geometry
from field_sim.errors import FieldSimError
from field_sim.geometry import Speeds

DEFAULT: Final = "paper"

Stance = Literal["front_edge", "goal_line"]
DefenderStance = Literal["nearest", "goal_side"]
Clearing = Literal["upfield", "wide", "side_line"]
ClearLength = Literal["forward", "half", "zone"]
PressedClearing = Literal["same", "upfield", "wide", "side_line"]
PossessionRule = Literal["window", "turnover"]
STANCES: Final[tuple[str, ...]] = get_args(Stance)
DEFENDER_STANCES: Final[tuple[str, ...]] = get_args(DefenderStance)
CLEARINGS: Final[tuple[str, ...]] = get_args(Clearing)
CLEAR_LENGTHS: Final[tuple[str, ...]] = get_args(ClearLength)
PRESSED_CLEARINGS: Final[tuple[str, ...]] = get_args(PressedClearing)
POSSESSION_RULES: Final[tuple[str, ...]] = get_args(PossessionRule)


_R = TypeVar("_R")


class ProfileError(FieldSimError):
    """A profile file that cannot be used (one line: the file, the field, what is wrong)."""


@dataclass(frozen=True)
class TrialRules:
    """When a trial stops without the paper's endings, and what a defender possession is.

    `safety_limit`: simulated seconds after which a trial still running is *unfinished*
    (the paper's trials always end; this is a net, not an outcome). `possession`:
    "window" counts defender contacts closer together than `window` seconds once;
    "turnover" counts once each time the defender gets the ball after anyone else.
    """

    safety_limit: float
    possession: PossessionRule
    window: float


@dataclass(frozen=True)
class GoalieRules:
    """Where the goalie waits while the ball is outside its penalty area.

    "goal_line": on the goal line (the back edge of its region), `line_depth` in front of
    it, on the bisector of the angle the goal mouth makes at the ball (it covers the
    shooting angle). "front_edge": on the point of its region's boundary nearest the ball.
    `reaction`: it walks for the ball as it was that many seconds ago (vision and motion
    latency); its grab feels the ball where it is.
    """

    stance: Stance
    line_depth: float
    reaction: float


@dataclass(frozen=True)
class DefenderRules:
    """The defender's home region, when it engages and where it clears the ball.

    The region reaches `reach` from its own end line (2700: its whole half) without the
    penalty area. It goes for a ball inside the region once the ball is within
    `engage_distance` of it or past it (larger than the field: at once); until then it keeps
    between the ball and its goal, facing the ball. While the ball is outside the region it
    waits on the region's boundary: at the point "nearest" the ball, or "goal_side", where
    the ball's line to its goal crosses it. It clears "upfield" straight towards the far
    end, "side_line" square to the nearer side line, "wide" `wide_angle` degrees from
    upfield towards it; `clear_length` "forward" with the kick table's forward kick, "half"
    with a kick as long as it takes to put the ball out of its half (§6.3.1: it clears the
    ball "from its defending zone (the half side of the field it defends)") and the forward
    kick where the side line comes first, "zone" with one as long as it takes to put the
    ball out of its region by whichever edge comes first (over a side line too); at most the
    longest pass. With an attacker within `press_distance` of the ball it clears `pressed`
    instead ("same": no differently).
    `reaction` as the goalie's.
    """

    reach: float
    stance: DefenderStance
    engage_distance: float
    clear: Clearing
    wide_angle: float
    reaction: float
    clear_length: ClearLength
    pressed: PressedClearing
    press_distance: float


@dataclass(frozen=True)
class GrabRules:
    """A grab of a free ball in reach fails with `failure`; one of a held ball takes it with
    `steal` (after the failure draw). A robot whose grab failed may try again `retry`
    seconds later (the grab is a motion, not an instant). No robot holds the ball longer
    than `hold_limit` seconds (the league's ball-holding rule): it lets the ball go."""

    failure: float
    steal: float
    retry: float
    hold_limit: float


@dataclass(frozen=True)
class WorldProfile:
    """One complete profile; `name` and `source` say where it came from."""

    name: str
    description: str
    trial: TrialRules
    goalie: GoalieRules
    defender: DefenderRules
    speeds: Speeds
    grab: GrabRules
    ball_deceleration: float
    kicks: tuple[geometry.KickSpec, ...]
    source: str

    def kick(self, kind: str) -> geometry.KickSpec:
        for spec in self.kicks:
            if spec.name == kind:
                return spec
        raise ProfileError(f"profile {self.name!r} has no {kind!r} kick")

    @property
    def kick_table(self) -> dict[str, geometry.KickSpec]:
        return {spec.name: spec for spec in self.kicks}

    def values(self) -> dict[str, Any]:
        """Every parameter (not the name, description or source), as plain data."""
        out = {
            "trial": asdict(self.trial),
            "goalie": asdict(self.goalie),
            "defender": _defender_values(self.defender),
            "speeds": asdict(self.speeds),
            "grab": asdict(self.grab),
            "ball": {"deceleration": self.ball_deceleration},
            "kicks": {spec.name: _kick_values(spec) for spec in self.kicks},
        }
        return out

    @property
    def digest(self) -> str:
        """Twelve hex digits of the parameters' hash: equal digests, equal worlds."""
        text = json.dumps(self.values(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    def stored(self) -> dict[str, Any]:
        """What a run keeps of its profile (its settings' `profile` key)."""
        return {"name": self.name, "digest": self.digest, "values": self.values()}


def _defender_values(rules: DefenderRules) -> dict[str, Any]:
    """The defender's parameters, without the clearing options at their neutral values
    (the kick table's length, no reaction to pressure): runs stored before those options
    existed played that world, and keep their digest."""
    values = asdict(rules)
    if rules.clear_length == "forward":
        del values["clear_length"]
    if rules.pressed == "same":
        del values["pressed"], values["press_distance"]
    return values


@functools.cache
def default_profile() -> WorldProfile:
    """The `paper` profile (read once)."""
    return load_profile(DEFAULT)


def packaged_names() -> tuple[str, ...]:
    folder = resources.files("field_sim").joinpath("profiles")
    return tuple(
        sorted(p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml"))
    )


def load_profile(name_or_path: str | None = None) -> WorldProfile:
    """The packaged profile of that name (default `paper`), or the TOML file at a path."""
    return _load(DEFAULT if name_or_path is None else name_or_path, ())


def profile_reference(name_or_path: str | None) -> str:
    """How another process finds the same profile: a packaged name as it is, a file by its
    absolute path (services may run in another directory)."""
    if name_or_path is None:
        return DEFAULT
    if name_or_path in packaged_names():
        return name_or_path
    return str(Path(name_or_path).resolve())


def resume_problem(settings: Mapping[str, object], profile: WorldProfile, run: str) -> str | None:
    """Why run `run`, stored with `settings`, may not go on under `profile` (None: it may)."""
    stored = settings.get("profile")
    if not isinstance(stored, Mapping):
        return (
            f"run {run!r} was recorded without a world profile, not under {profile.name!r} "
            "(choose another --run name)"
        )
    if stored.get("digest") != profile.digest:
        return (
            f"run {run!r} was recorded under profile {stored.get('name')!r} "
            f"({stored.get('digest')}), not {profile.name!r} ({profile.digest}) "
            "(choose another --run name)"
        )
    return None


# --- loading ------------------------------------------------------------------------------

_TOP: Final = ("name", "description", "base", "trial", "goalie", "defender", "speeds", "grab",
               "ball", "kicks")  # fmt: skip
_KICK_FIELDS: Final = ("angle", "distance", "distance_sd", "angle_sd", "rmin", "rmax")


def _load(name_or_path: str, chain: tuple[str, ...]) -> WorldProfile:
    text, label, source = _read(name_or_path)
    if source in chain:
        raise ProfileError(f"{label}: field 'base' makes a cycle ({' -> '.join((*chain, source))})")
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ProfileError(f"{label}: not valid TOML ({error})") from None
    return parse_profile(document, label, source, chain)


def _read(name_or_path: str) -> tuple[str, str, str]:
    if name_or_path in packaged_names():
        label = f"{name_or_path}.toml"
        source = resources.files("field_sim").joinpath(f"profiles/{label}")
        try:
            return source.read_text(encoding="utf-8"), label, name_or_path
        except OSError as error:  # a broken installation, not a user's mistake
            raise ProfileError(f"{label}: cannot read the packaged profile ({error})") from None
    path = Path(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        known = ", ".join(packaged_names())
        raise ProfileError(
            f"{name_or_path}: no such profile file (the packaged profiles are {known})"
        ) from None
    except IsADirectoryError:
        raise ProfileError(f"{name_or_path}: cannot read the file (Is a directory)") from None
    except (OSError, UnicodeDecodeError) as error:
        reason = error.strerror if isinstance(error, OSError) and error.strerror else str(error)
        raise ProfileError(f"{name_or_path}: cannot read the file ({reason})") from None
    return text, name_or_path, str(path.resolve())


def parse_profile(
    document: Mapping[str, Any], label: str, source: str, chain: tuple[str, ...] = ()
) -> WorldProfile:
    """The profile in a parsed TOML `document`; `label` names it in errors. Without `base`
    every field must be there; with one, the file sets only what differs from it."""
    _only(document, _TOP, "", label)
    name = document.get("name")
    if not isinstance(name, str) or not name.strip():
        raise ProfileError(f"{label}: field 'name' must be a non-empty string")
    description = document.get("description", "")
    if not isinstance(description, str):
        raise ProfileError(f"{label}: field 'description' must be a string")
    base: WorldProfile | None = None
    if "base" in document:
        base_name = document["base"]
        if not isinstance(base_name, str) or not base_name:
            raise ProfileError(f"{label}: field 'base' must be a profile name or file")
        if base_name not in packaged_names() and not Path(base_name).is_absolute():
            # A relative base is beside the file that names it.
            base_name = str(Path(source).parent / base_name)
        base = _load(base_name, (*chain, source))
    trial = _section(document, "trial", TrialRules, base.trial if base else None, label)
    goalie = _section(document, "goalie", GoalieRules, base.goalie if base else None, label)
    defender = _section(document, "defender", DefenderRules, base.defender if base else None, label)
    speeds = _section(document, "speeds", Speeds, base.speeds if base else None, label)
    grab = _section(document, "grab", GrabRules, base.grab if base else None, label)
    ball = _table(document, "ball", label, required=base is None)
    _only(ball, ("deceleration",), "ball.", label)
    if "deceleration" in ball:
        deceleration = _number(ball["deceleration"], "ball.deceleration", label, 1.0, 10_000.0)
    elif base is not None:
        deceleration = base.ball_deceleration
    else:
        raise ProfileError(f"{label}: missing field 'ball.deceleration'")
    kicks = _kicks(_table(document, "kicks", label, required=base is None), base, label)
    if speeds.with_ball > max(speeds.forward, speeds.side):
        raise ProfileError(
            f"{label}: field 'speeds.with_ball' ({speeds.with_ball:g}) must not exceed the "
            f"fastest walk without the ball ({max(speeds.forward, speeds.side):g})"
        )
    return WorldProfile(
        name=name,
        description=description,
        trial=trial,
        goalie=goalie,
        defender=defender,
        speeds=speeds,
        grab=grab,
        ball_deceleration=deceleration,
        kicks=kicks,
        source=source,
    )


# Each numeric field: (lowest, highest) it may be.
_RANGES: Final[dict[str, tuple[float, float]]] = {
    "trial.safety_limit": (1.0, 86400.0),
    "trial.window": (0.0, 60.0),
    "goalie.line_depth": (geometry.ROBOT_LENGTH / 2, geometry.PENALTY_DEPTH),
    "goalie.reaction": (0.0, 5.0),
    "defender.reaction": (0.0, 5.0),
    "defender.wide_angle": (0.0, 90.0),
    "defender.reach": (geometry.PENALTY_DEPTH, 2 * geometry.FIELD_HALF_X),
    "defender.engage_distance": (0.0, 100_000.0),
    "defender.press_distance": (0.0, 10_000.0),
    "speeds.forward": (1.0, 2000.0),
    "speeds.side": (1.0, 2000.0),
    "speeds.turn": (0.01, 20.0),
    "speeds.with_ball": (1.0, 2000.0),
    "grab.failure": (0.0, 1.0),
    "grab.steal": (0.0, 1.0),
    "grab.retry": (0.0, 10.0),
    "grab.hold_limit": (0.5, 3600.0),
}
_CHOICES: Final[dict[str, tuple[str, ...]]] = {
    "trial.possession": POSSESSION_RULES,
    "goalie.stance": STANCES,
    "defender.clear": CLEARINGS,
    "defender.clear_length": CLEAR_LENGTHS,
    "defender.pressed": PRESSED_CLEARINGS,
    "defender.stance": DEFENDER_STANCES,
}


def _section(
    document: Mapping[str, Any], key: str, kind: type[_R], base: _R | None, label: str
) -> _R:
    table = _table(document, key, label, required=base is None)
    names = tuple(f.name for f in fields(kind))  # type: ignore[arg-type]
    _only(table, names, f"{key}.", label)
    values: dict[str, object] = {}
    for name in names:
        where = f"{key}.{name}"
        if name not in table:
            if base is None:
                raise ProfileError(f"{label}: missing field '{where}'")
            values[name] = getattr(base, name)
            continue
        value = table[name]
        if where in _CHOICES:
            choices = _CHOICES[where]
            if value not in choices:
                raise ProfileError(
                    f"{label}: field '{where}' must be one of {', '.join(choices)}, got {value!r}"
                )
            values[name] = value
        else:
            low, high = _RANGES[where]
            values[name] = _number(value, where, label, low, high)
    return kind(**values)


def _kicks(
    table: Mapping[str, Any], base: WorldProfile | None, label: str
) -> tuple[geometry.KickSpec, ...]:
    _only(table, geometry.KICK_TYPES, "kicks.", label)
    out = []
    for kind in geometry.KICK_TYPES:
        prefix = f"kicks.{kind}"
        given = table.get(kind)
        if given is None:
            if base is None:
                raise ProfileError(f"{label}: missing field '{prefix}'")
            out.append(base.kick(kind))
            continue
        if not isinstance(given, dict):
            raise ProfileError(
                f"{label}: field '{prefix}' must be a table, got {_type_name(given)}"
            )
        _only(given, _KICK_FIELDS, f"{prefix}.", label)
        values = _kick_values(base.kick(kind)) if base is not None else {}
        for key in _KICK_FIELDS:
            if key in given:
                low, high = _KICK_RANGES[key]
                values[key] = _number(given[key], f"{prefix}.{key}", label, low, high)
            elif key not in values:
                raise ProfileError(f"{label}: missing field '{prefix}.{key}'")
        if values["rmax"] < values["rmin"]:
            raise ProfileError(
                f"{label}: field '{prefix}.rmax' ({values['rmax']:g}) must be at least "
                f"rmin ({values['rmin']:g})"
            )
        out.append(
            geometry.KickSpec(
                kind,
                math.radians(values["angle"]),
                values["distance"],
                values["distance_sd"],
                math.radians(values["angle_sd"]),
                values["rmin"],
                values["rmax"],
            )
        )
    return tuple(out)


_KICK_RANGES: Final[dict[str, tuple[float, float]]] = {
    "angle": (-180.0, 180.0),
    "distance": (100.0, 10_000.0),
    "distance_sd": (0.0, 1.0),
    "angle_sd": (0.0, 45.0),
    "rmin": (1.0, 2000.0),
    "rmax": (1.0, 2000.0),
}


def _kick_values(spec: geometry.KickSpec) -> dict[str, float]:
    """A kick as the file writes it: angles in degrees (rounded to what a file can say)."""
    return {
        "angle": round(math.degrees(spec.angle), 9),
        "distance": spec.distance,
        "distance_sd": spec.distance_sd,
        "angle_sd": round(math.degrees(spec.angle_sd), 9),
        "rmin": spec.rmin,
        "rmax": spec.rmax,
    }


def _table(
    document: Mapping[str, Any], key: str, label: str, *, required: bool
) -> Mapping[str, Any]:
    if key not in document:
        if required:
            raise ProfileError(f"{label}: missing field '{key}'")
        return {}
    value = document[key]
    if not isinstance(value, dict):
        raise ProfileError(f"{label}: field '{key}' must be a table, got {_type_name(value)}")
    return value


def _only(table: Mapping[str, Any], allowed: tuple[str, ...], prefix: str, label: str) -> None:
    for key in table:
        if key not in allowed:
            raise ProfileError(
                f"{label}: unknown field '{prefix}{key}' (expected {', '.join(allowed)})"
            )


def _number(value: object, where: str, label: str, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProfileError(f"{label}: field '{where}' must be a number, got {_type_name(value)}")
    if not math.isfinite(value):
        raise ProfileError(f"{label}: field '{where}' must be finite, got {value}")
    if not low <= value <= high:
        raise ProfileError(
            f"{label}: field '{where}' must be between {low:g} and {high:g}, got {value:g}"
        )
    return float(value)


def _type_name(value: object) -> str:
    names = {str: "a string", bool: "a boolean", int: "an integer", float: "a float",
             list: "an array", dict: "a table"}  # fmt: skip
    return names.get(type(value), f"a {type(value).__name__}")
