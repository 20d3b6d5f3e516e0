"""The sweep file: parse and check ``SWEEP.toml`` into a frozen :class:`SweepSpec`.

A sweep file names the base Scenario (preset, config file, fixed overrides), the Scenario keys
to vary (``[grid]``: every combination; ``[random]``: ``count`` seeded uniform draws), the
seeds, and the stages each trial runs (``[stages.design]``, ``[stages.energy]``,
``[stages.train]``, ``[stages.flip]``, ``[stages.twin]``). ``docs/sweep.md`` has the format.

Every mistake a user can make in the file raises :class:`~tetherperch.errors.UserError` with
one line naming the file, the field, the value and what was expected. Bounds of the varied
values are *not* checked here: a point outside a Scenario bound is a trial recorded as
invalid (``trials.trial_scenario``), not a broken sweep.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from tetherperch.approach.trajectory import SWINGS
from tetherperch.config import (
    ALIASES,
    MAX_CONFIG_BYTES,
    ConfigError,
    Scenario,
    did_you_mean,
    load_scenario,
)
from tetherperch.errors import UserError
from tetherperch.flip.controllers import controller_names
from tetherperch.io import read_small_text

__all__ = [
    "ALIASES",
    "EnergyStage",
    "FlipStage",
    "Stages",
    "SweepSpec",
    "TrainStage",
    "TwinStage",
    "expand_points",
    "load_spec",
    "parse_spec",
    "spec_hash",
]

# ALIASES (tetherperch.config): keys a sweep may vary that are other names of Scenario
# fields, name -> (field, factor on the value), e.g. branch.diameter_m.
MAX_EPISODES = 100_000
MAX_TRIALS = 1_000_000
#: Seeds a trial may use: numpy's legacy ``RandomState`` takes [0, 2^32 - 1], and every
#: trial seed (plus its episode offsets) must fit any of numpy's generators.
MAX_SEED = 2**32 - 1
#: The largest integer a sweep file may give for a float: float() of a bigger one overflows.
MAX_FLOAT_INT = int(1.7976931348623157e308)
_RANGE = frozenset({"min", "max", "num"})  # a grid axis given as a linspace
_TOP = ("sweep", "base", "grid", "random", "stages")


@dataclass(frozen=True)
class EnergyStage:
    """Energy budget and approach energy; ``added_mass``: ``kit`` (rope + weight) or
    ``scenario`` (``energy.added_mass_fraction``, the paper's 8 %)."""

    added_mass: str = "kit"


@dataclass(frozen=True)
class TrainStage:
    """SAC training of the flip for this trial's Scenario; 0 timesteps: ``learn.timesteps``."""

    timesteps: int = 0


@dataclass(frozen=True)
class FlipStage:
    """Flip evaluation of each controller on ``episodes`` seeded episodes."""

    controllers: tuple[str, ...] = ("baseline",)
    episodes: int = 64
    randomize: bool = False


@dataclass(frozen=True)
class TwinStage:
    """Monte Carlo of the whole mission in the MuJoCo twin (``twin.mission.monte_carlo``)."""

    runs: int = 8
    jobs: int = 1
    swing: str = "figure8"  # the approach's swing: "inplane" (the paper's) or "figure8"


@dataclass(frozen=True)
class Stages:
    """Which stages each trial runs, in this order; None: not run."""

    design: bool = False
    energy: EnergyStage | None = None
    train: TrainStage | None = None
    flip: FlipStage | None = None
    twin: TwinStage | None = None

    def names(self) -> tuple[str, ...]:
        """The stages that run, in order."""
        return tuple(f.name for f in fields(self) if getattr(self, f.name))


@dataclass(frozen=True)
class SweepSpec:
    """One sweep, resolved: the base Scenario, the points, the seeds and the stages."""

    path: Path  # the sweep file
    name: str
    base: Scenario  # preset + config + [base.set] (+ command-line --set), validated
    grid: tuple[tuple[str, tuple[float, ...]], ...]  # key -> values, file order
    random: tuple[tuple[str, float, float], ...]  # key, low, high (uniform)
    count: int  # random draws (1 when there is no [random])
    random_seed: int
    seeds: tuple[int, ...]
    controller: str  # whose flip/twin numbers make the headline columns
    skip_infeasible: bool  # skip train/flip/twin where the design does not wrap or hold
    stages: Stages = field(default_factory=Stages)

    @property
    def keys(self) -> tuple[str, ...]:
        """The varied keys: grid keys, then random keys."""
        return tuple(k for k, _ in self.grid) + tuple(k for k, _, _ in self.random)

    @property
    def n_points(self) -> int:
        """Design points: grid combinations x random draws."""
        return math.prod(len(v) for _, v in self.grid) * self.count

    @property
    def n_trials(self) -> int:
        """Trials: points x seeds."""
        return self.n_points * len(self.seeds)


# ---------------------------------------------------------------------------- parsing


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"tether": {"length_m": v}}`` and ``{"tether.length_m": v}`` both to dotted keys.

    Only a section's table is opened: below section.key a table is the key's value (a range
    {min, max, num}, or a mistake that the key's reader names as it is)."""
    out: dict[str, Any] = {}
    for k, v in table.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and "." not in name:
            out.update(_flat(v, f"{name}."))
        else:
            out[name] = v
    return out


class _Reader:
    """Error messages that name the sweep file."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, name: str, value: Any, expected: str) -> UserError:
        shown = value if isinstance(value, str) and value.startswith("<") else repr(value)
        return UserError(f"{self.path}: {name} = {shown}: expected {expected}")

    def unknown(self, name: str, allowed: tuple[str, ...] | list[str]) -> UserError:
        hint = did_you_mean(name.rsplit(".", 1)[-1], allowed)
        return UserError(
            f"{self.path}: {name}: unknown key{hint}; expected one of {', '.join(allowed)}"
        )

    def table(
        self, data: dict[str, Any], name: str, allowed: tuple[str, ...] | None = None
    ) -> dict[str, Any]:
        """The sub-table ``name`` of ``data`` ({} if absent); ``allowed`` None: any key."""
        value = data.get(name.rsplit(".", 1)[-1], {})
        if not isinstance(value, dict):
            raise self.fail(name, value, f"a [{name}] table")
        for k in value:
            if allowed is not None and k not in allowed:
                raise self.unknown(f"{name}.{k}", allowed)
        return value

    def integer(self, name: str, value: Any, lo: int, hi: int | None = None) -> int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        if ok and abs(value) > 10**30:  # a 400-digit TOML integer: no repr of it is useful
            raise self.fail(name, f"<{len(str(abs(value)))}-digit integer>", "a smaller integer")
        if not ok or value < lo or (hi is not None and value > hi):
            span = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
            raise self.fail(name, value, span)
        return int(value)

    def boolean(self, name: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.fail(name, value, "true or false")
        return value

    def choice(self, name: str, value: Any, options: tuple[str, ...]) -> str:
        if value not in options:
            raise self.fail(name, value, f"one of {', '.join(options)}")
        return str(value)

    def number(self, name: str, value: Any, integer: bool) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(name, value, "an integer" if integer else "a number")
        if isinstance(value, int) and abs(value) > MAX_FLOAT_INT:  # float(value) overflows
            raise self.fail(
                name, f"<{len(str(abs(value)))}-digit integer>", "a number within float range"
            )
        if not math.isfinite(value):
            raise self.fail(name, value, "a finite number")
        if integer and not float(value).is_integer():
            raise self.fail(name, value, "an integer (the field is an integer)")
        return int(value) if integer else float(value)


def _field_kind(key: str, r: _Reader, where: str) -> bool:
    """Whether ``key`` (section.field or an alias) is an integer field (a flag is one: its
    points are 0 and 1, as before issue 21 made flags bools); UserError if unknown."""
    target = ALIASES.get(key, (key, 1.0))[0]
    section, _, name = target.partition(".")
    sections = [f.name for f in fields(Scenario) if f.name != "name"]
    if section not in sections or not name:
        raise UserError(
            f"{r.path}: {where}.{key}: unknown Scenario key; expected section.key with a "
            f"section of {', '.join(sections)}"
        )
    obj = getattr(Scenario(), section)
    known = [f.name for f in fields(obj)]
    if name not in known:
        extra = [a.split(".", 1)[1] for a in ALIASES if a.startswith(f"{section}.")]
        raise r.unknown(f"{where}.{key}", sorted(known + extra))
    return isinstance(getattr(obj, name), int)  # bool included: a flag varies over 0 and 1


def _is_flag(key: str) -> bool:
    """Whether ``key`` (a known section.field) is a true / false field."""
    section, _, name = ALIASES.get(key, (key, 1.0))[0].partition(".")
    return isinstance(getattr(getattr(Scenario(), section), name), bool)


def _flag_points(key: str, value: Any) -> Any:
    """A flag's grid or range values with true / false read as 1 / 0 (the points a flag takes)."""
    if not _is_flag(key):
        return value
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, list):
        return [int(v) if isinstance(v, bool) else v for v in value]
    if isinstance(value, dict):
        return {k: int(v) if isinstance(v, bool) else v for k, v in value.items()}
    return value


def _grid_values(key: str, value: Any, r: _Reader, integer: bool) -> tuple[float, ...]:
    name = f"grid.{key}"
    if isinstance(value, list):
        if not value:
            raise r.fail(name, value, "a non-empty list of numbers")
        vals = [r.number(name, v, integer) for v in value]
    elif isinstance(value, dict) and set(value) == _RANGE:
        lo, hi = (r.number(f"{name}.{k}", value[k], integer) for k in ("min", "max"))
        num = r.integer(f"{name}.num", value["num"], 1, 10_000)
        if hi < lo:
            raise r.fail(f"{name}.max", hi, f">= {name}.min = {lo:g}")
        raw = np.linspace(lo, hi, num)
        # 12 significant digits: 0.095, not 0.09500000000000001, in the table and the Scenario
        vals = [int(np.rint(v)) if integer else float(f"{v:.12g}") for v in raw]
    else:
        raise r.fail(name, value, "a list of numbers or a table {min, max, num}")
    if len(set(vals)) != len(vals):
        raise r.fail(name, value, "distinct values")
    return tuple(vals)


def _random_range(key: str, value: Any, r: _Reader, integer: bool) -> tuple[float, float]:
    name = f"random.{key}"
    if not (isinstance(value, list) and len(value) == 2):
        raise r.fail(name, value, "[low, high]")
    lo, hi = (r.number(name, v, integer) for v in value)
    if hi < lo:
        raise r.fail(name, value, "[low, high] with low <= high")
    return lo, hi


def _seeds(value: Any, r: _Reader) -> tuple[int, ...]:
    if isinstance(value, int) and not isinstance(value, bool):
        return tuple(range(r.integer("sweep.seeds", value, 1, 100_000)))
    if not isinstance(value, list) or not value:
        raise r.fail("sweep.seeds", value, "a non-empty list of integers >= 0, or a count")
    seeds = tuple(r.integer("sweep.seeds", s, 0, MAX_SEED) for s in value)
    if len(set(seeds)) != len(seeds):
        raise r.fail("sweep.seeds", value, "distinct seeds")
    return seeds


def _stages(data: dict[str, Any], r: _Reader, controller: str) -> Stages:
    names = tuple(f.name for f in fields(Stages))
    st = r.table(data, "stages", names)
    for k, v in st.items():
        if not isinstance(v, dict):
            raise r.fail(f"stages.{k}", v, f"a [stages.{k}] table")
    if not st:
        raise UserError(
            f"{r.path}: stages: no stage; expected at least one of "
            + ", ".join(f"[stages.{n}]" for n in names)
        )
    out: dict[str, Any] = {}
    if "design" in st:
        r.table(st, "stages.design", ())
        out["design"] = True
    if "energy" in st:
        t = r.table(st, "stages.energy", ("added_mass",))
        out["energy"] = EnergyStage(
            r.choice("stages.energy.added_mass", t.get("added_mass", "kit"), ("kit", "scenario"))
        )
    if "train" in st:
        t = r.table(st, "stages.train", ("timesteps",))
        steps = r.integer("stages.train.timesteps", t.get("timesteps", 0), 0, 100_000_000)
        out["train"] = TrainStage(steps)
    if "flip" in st:
        t = r.table(st, "stages.flip", ("controllers", "episodes", "randomize"))
        ctrls = t.get("controllers", [controller])
        if not isinstance(ctrls, list) or not ctrls:
            raise r.fail("stages.flip.controllers", ctrls, "a non-empty list of controllers")
        ctrls = tuple(r.choice("stages.flip.controllers", c, controller_names()) for c in ctrls)
        if len(set(ctrls)) != len(ctrls):
            raise r.fail("stages.flip.controllers", list(ctrls), "distinct controllers")
        if controller not in ctrls:
            raise r.fail(
                "sweep.controller", controller, f"one of stages.flip.controllers {list(ctrls)}"
            )
        out["flip"] = FlipStage(
            ctrls,
            r.integer("stages.flip.episodes", t.get("episodes", 64), 1, MAX_EPISODES),
            r.boolean("stages.flip.randomize", t.get("randomize", False)),
        )
    if "twin" in st:
        t = r.table(st, "stages.twin", ("runs", "jobs", "swing"))
        swing = r.choice("stages.twin.swing", t.get("swing", "figure8"), SWINGS)
        out["twin"] = TwinStage(
            r.integer("stages.twin.runs", t.get("runs", 8), 1, 1_000_000),
            r.integer("stages.twin.jobs", t.get("jobs", 1), 1, 1024),
            swing,
        )
    return Stages(**out)


def _base(data: dict[str, Any], r: _Reader, cli: tuple[str, str | None, tuple[str, ...]]):
    """The base Scenario: [base] preset/config (else the command line's), [base.set], --set."""
    b = r.table(data, "base", ("preset", "config", "set"))
    preset = b.get("preset", cli[0])
    if not isinstance(preset, str):
        raise r.fail("base.preset", preset, "a preset name")
    config = b.get("config")
    if config is not None:
        if not isinstance(config, str):
            raise r.fail("base.config", config, "a path to a TOML file")
        config = str((r.path.parent / config).resolve())  # relative to the sweep file
    elif cli[1] is not None:
        config = cli[1]
    sets = b.get("set", {})
    if not isinstance(sets, dict):
        raise r.fail("base.set", sets, "a [base.set] table of section.key = value")
    items = []
    flat = _flat(sets)
    for alias, (target, _) in ALIASES.items():
        if alias in flat and target in flat:  # --set items apply in turn: check the table
            raise r.fail(f"base.set.{alias}", flat[alias], f"one of {alias} and {target}, not both")
    for k, v in flat.items():
        if isinstance(v, bool):  # a flag (learn.randomize = false); a number field refuses it
            items.append(f"{k}={str(v).lower()}")
            continue
        if not isinstance(v, int | float):
            raise r.fail(f"base.set.{k}", v, "a number")
        if isinstance(v, int) and abs(v) > MAX_FLOAT_INT:
            raise r.fail(f"base.set.{k}", f"<{len(str(abs(v)))}-digit integer>", "a number")
        items.append(f"{k}={v!r}")
    try:
        return load_scenario(preset, config, (*items, *cli[2]))
    except ConfigError as exc:
        msg = str(exc).replace("(--set)", "([base.set] or --set)")
        raise UserError(f"{r.path}: base: {msg}") from None


def parse_spec(
    data: dict[str, Any],
    path: str | Path,
    preset: str = "paper",
    config: str | None = None,
    sets: tuple[str, ...] | list[str] = (),
) -> SweepSpec:
    """Check a parsed sweep file and resolve it; ``preset``/``config``/``sets`` come from the
    command line (the file's ``[base]`` preset and config win; ``sets`` apply last).

    Raises:
        UserError: an unknown table or key, a bad value, no stage, too many trials.
    """
    r = _Reader(Path(path))
    for k in data:
        if k not in _TOP:
            raise r.unknown(k, _TOP)
    sw = r.table(data, "sweep", ("name", "seeds", "controller", "skip_infeasible"))
    name = sw.get("name", r.path.stem)
    if not isinstance(name, str) or not name:
        raise r.fail("sweep.name", name, "a non-empty string")
    controller = r.choice("sweep.controller", sw.get("controller", "baseline"), controller_names())
    grid = []
    for k, v in _flat(r.table(data, "grid")).items():
        kind = _field_kind(k, r, "grid")  # a known key before its values are read
        grid.append((k, _grid_values(k, _flag_points(k, v), r, kind)))
    rnd_raw = dict(r.table(data, "random"))
    count = r.integer("random.count", rnd_raw.pop("count", "<missing>" if rnd_raw else 1), 1)
    rseed = r.integer("random.seed", rnd_raw.pop("seed", 0), 0, MAX_SEED)
    random = []
    for k, v in _flat(rnd_raw).items():
        kind = _field_kind(k, r, "random")
        lo, hi = _random_range(k, _flag_points(k, v), r, kind)
        random.append((k, lo, hi))
    if count > 1 and not random:
        raise UserError(f"{r.path}: random.count = {count}: expected [random] ranges to draw")
    varied = [k for k, _ in grid] + [k for k, _, _ in random]
    targets = [ALIASES.get(k, (k, 1.0))[0] for k in varied]
    for k, t in zip(varied, targets, strict=True):
        if targets.count(t) > 1:
            raise UserError(f"{r.path}: {k}: varied twice (grid/random/alias); expected once")
    spec = SweepSpec(
        path=r.path,
        name=name,
        base=_base(data, r, (preset, config, tuple(sets))),
        grid=tuple(grid),
        random=tuple(random),
        count=count,
        random_seed=rseed,
        seeds=_seeds(sw.get("seeds", [0]), r),
        controller=controller,
        skip_infeasible=r.boolean("sweep.skip_infeasible", sw.get("skip_infeasible", True)),
        stages=_stages(data, r, controller),
    )
    if spec.n_trials > MAX_TRIALS:
        raise UserError(
            f"{r.path}: {spec.n_trials} trials (points x seeds): expected at most {MAX_TRIALS}"
        )
    return spec


def load_spec(
    path: str | Path,
    preset: str = "paper",
    config: str | None = None,
    sets: tuple[str, ...] | list[str] = (),
) -> SweepSpec:
    """Read and check ``SWEEP.toml`` (see :func:`parse_spec`).

    Raises:
        UserError: missing or unreadable file, malformed TOML, or anything parse_spec rejects.
    """
    p = Path(path)
    text = read_small_text(p, "SWEEP.toml", MAX_CONFIG_BYTES, "a sweep TOML file", UserError)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{p}: malformed TOML ({exc}); expected a sweep TOML file") from None
    return parse_spec(data, p, preset, config, sets)


# ---------------------------------------------------------------------------- expansion


def expand_points(spec: SweepSpec) -> list[tuple[tuple[str, float], ...]]:
    """Every design point as ``((key, value), ...)``: grid combinations (the last key varies
    fastest) times the ``count`` seeded random draws (``random.seed``)."""
    rng = np.random.default_rng(spec.random_seed)
    draws = []
    for _ in range(spec.count):
        one: list[tuple[str, float]] = []
        for k, lo, hi in spec.random:
            if isinstance(lo, int) and isinstance(hi, int):
                one.append((k, int(rng.integers(lo, hi + 1))))
            else:
                one.append((k, float(rng.uniform(lo, hi))))
        draws.append(tuple(one))
    combos = itertools.product(*[[(k, v) for v in vals] for k, vals in spec.grid])
    return [tuple(c) + d for c in combos for d in draws]


def spec_hash(spec: SweepSpec) -> str:
    """A digest of everything that decides the trials' results (not the file's path or name):
    ``--resume`` refuses a table that a different sweep wrote."""
    obj = {
        "base": spec.base.to_dict(),
        "grid": spec.grid,
        "random": spec.random,
        "count": spec.count,
        "random_seed": spec.random_seed,
        "seeds": spec.seeds,
        "controller": spec.controller,
        "skip_infeasible": spec.skip_infeasible,
        "stages": dataclasses.asdict(spec.stages),
    }
    text = json.dumps(obj, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
