"""The mission's phases in the twin, each flown from where the last one left the drone.

- :func:`fly_approach`: the approach plan's set-points with the SE(3) position loop (hold,
  descend, the wind-up and throw, then the hover while the weight wraps, §III-A); watches
  the rope's first touch of the branch, the weight's turns round it, the tether striking
  itself (§V-C), and measures the rope wound when the hover ends.
- :func:`fly_to_flip`: round the branch to the flip start and hold there (§III-B).
- :func:`fly_flip`: the flip controller under test (the baseline or the SAC policy, the same
  callables ``flip`` scores) sends roll set-point steps at ``flip.control_rate_hz`` with the
  observation of the flip MDP; the attitude loop tracks them at the flip's collective; the
  MDP's disarm test ends it (§III-B).
- :func:`hang`: thrust off; the perch holds if the wound rope does not slide (§V-D).

Each returns a frozen result; a phase that ends the run says so in its ``outcome``. All of
them share one :class:`Flight`: the running twin, the controller's numbers, the recorder,
the run's perturbation and its noise. The control loop runs at ``control.rate_hz``; MuJoCo
steps in between in C; the samples, the strike checks of the wrap and the flip's decisions
come at ``flip.control_rate_hz``; a strike of the drone is looked for at every control tick.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from tetherperch.config import Scenario
from tetherperch.flip import rules
from tetherperch.flip.dynamics import (
    make_state,
    next_setpoint,
    rest_position,
)
from tetherperch.twin import rope
from tetherperch.twin.control import ControlParams, attitude_thrusts, position_thrusts, roll_rot
from tetherperch.twin.outcome import Outcome
from tetherperch.twin.recorder import Phase, Recorder, roll_rad
from tetherperch.twin.sim import TwinSim

__all__ = [
    "ApproachResult",
    "Flight",
    "FlipResult",
    "FlipSchedule",
    "HangResult",
    "Perturbation",
    "SlipProbe",
    "Track",
    "fly_approach",
    "fly_flip",
    "fly_to_flip",
    "hang",
    "rest_target",
]


@dataclass(frozen=True)
class Perturbation:
    """One run's disturbances (``[twin] perturb_*``, drawn in twin/mission.py)."""

    start_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) start offset
    time_scale: float = 1.0  # the wind-up's durations times this
    accel_scale: float = 1.0  # its accelerations times this
    gust_n: np.ndarray = field(default_factory=lambda: np.zeros(3))  # (3,) horizontal force
    gust_start_s: float = math.inf
    gust_s: float = 0.0
    noise_m: float = 0.0  # std of the position the approach loop feeds back

    def gust_at(self, t_s: float) -> np.ndarray:
        on = self.gust_start_s <= t_s < self.gust_start_s + self.gust_s
        return self.gust_n if on else np.zeros(3)


@dataclass(frozen=True)
class Track:
    """Position set-points with their feed-forward, one row per ``rate_hz`` from ``t0_s``;
    each row holds from its time to the next (a flight stack's zero-order hold)."""

    pos_m: np.ndarray  # (T, 3)
    vel_mps: np.ndarray  # (T, 3)
    acc_mps2: np.ndarray  # (T, 3)
    rate_hz: float
    t0_s: float = 0.0
    # the rows as float lists, for the 500 Hz loop
    _rows: tuple[list, list, list] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rows = (self.pos_m.tolist(), self.vel_mps.tolist(), self.acc_mps2.tolist())
        object.__setattr__(self, "_rows", rows)

    def at(self, t_s: float) -> tuple[list[float], list[float], list[float]]:
        """(position, velocity, acceleration) set-points held at ``t_s``."""
        k = self.row(t_s)
        return self._rows[0][k], self._rows[1][k], self._rows[2][k]

    def row(self, t_s: float) -> int:
        k = int((t_s - self.t0_s) * self.rate_hz + 1e-6)
        return min(max(k, 0), len(self.pos_m) - 1)

    @property
    def end_s(self) -> float:
        return self.t0_s + len(self.pos_m) / self.rate_hz


@dataclass(frozen=True)
class FlipSchedule:
    """The flip rows of a flight plan as a flight stack replays them (twin/mission.py): from
    row k's time on it flies row k's roll set-point at row k's collective, one row per
    ``flip.control_rate_hz`` step, and disarms when the rows end (the plan's first
    ``disarm`` row); a plan whose flip never disarms ends without a disarm."""

    roll_setpoint_rad: np.ndarray  # (K,)
    thrust_n: np.ndarray  # (K,) collective
    disarms: bool  # the plan disarms after its last flip row

    def __post_init__(self) -> None:
        if self.roll_setpoint_rad.shape != self.thrust_n.shape or self.thrust_n.ndim != 1:
            raise ValueError("FlipSchedule: roll set-points and thrusts must be (K,) alike")


@dataclass
class Flight:
    """What the phases of one run share (built by twin/mission.py and twin/perch.py)."""

    sim: TwinSim
    sc: Scenario
    params: ControlParams
    rec: Recorder
    rng: np.random.Generator
    pert: Perturbation = field(default_factory=Perturbation)
    max_penetration_m: float = -math.inf  # deepest capsule centre inside the branch so far

    def __post_init__(self) -> None:
        self._ticks()

    def set_timestep(self, dt_s: float) -> None:
        """Step the physics by ``dt_s`` from now on (the control ticks keep their rate)."""
        self.sim.set_timestep(dt_s)
        self._ticks()

    def _ticks(self) -> None:
        dt = self.sim.timestep_s
        #: physics steps per control tick, ticks per sample (the flip's rate), their lengths
        self.steps_per_tick = max(1, round(1.0 / (self.sc.control.rate_hz * dt)))
        self.ticks_per_sample = max(
            1, round(self.sc.control.rate_hz / self.sc.flip.control_rate_hz)
        )
        self.tick_s = self.steps_per_tick * dt
        self.sample_s = self.ticks_per_sample * self.tick_s

    def check_penetration(self) -> None:
        self.max_penetration_m = max(self.max_penetration_m, self.sim.penetration_m())

    def drone_strike(self) -> Outcome | None:
        """A rotor on the rope or the drone on the branch, this step (armed)."""
        if self.sim.touch_counts()[0] <= 0.0:
            return None
        c = self.sim.contacts()
        if c.rotor_on_rope:
            return Outcome.PROPELLER_STRIKE
        if c.drone_on_branch:
            return Outcome.BRANCH_STRIKE
        return None


def _position_tick(f: Flight, track: Track, ff_acc: tuple[float, float, float]) -> bool:
    """One control tick of the position loop on ``track``; False when unstable."""
    sim = f.sim
    t = sim.time_s
    pos, vel, rot, omega = sim.drone()
    if f.pert.noise_m > 0.0:
        pos = (np.asarray(pos) + f.pert.noise_m * f.rng.standard_normal(3)).tolist()
    p, v, a = track.at(t)
    acc = (a[0] + ff_acc[0], a[1] + ff_acc[1], a[2] + ff_acc[2])
    u, _ = position_thrusts(f.params, pos, vel, rot, omega, p, v, acc)
    sim.set_thrusts(u)
    sim.push_drone(f.pert.gust_at(t))
    return sim.step(f.steps_per_tick)


# ---------------------------------------------------------------------------- approach


@dataclass(frozen=True)
class ApproachResult:
    """The approach and the wrap hover (§III-A)."""

    outcome: Outcome | None  # None: the rope is wound and the run goes on
    contact_time_s: float  # first tether-branch contact, mission time; nan: none
    wraps: float  # turns of the weight round the branch, contact to the end of the hover
    wrap_time_s: float  # contact to the weight's last full turn; nan: not one turn
    wound_turns: float  # rope lying on the branch when the hover ends
    strikes: int  # samples with the weight on the rope or the two sides touching


def _sides_touching(c, ends: np.ndarray, rc_m: float) -> bool:
    """The weight on the rope, or a capsule of the drone side on one of the weight side
    (either side of the run of capsules within ``rope.NEAR_BRANCH_M`` of the branch)."""
    near = np.flatnonzero(rope.on_branch(ends, rc_m, rope.NEAR_BRANCH_M))
    if near.size == 0:
        return False
    if np.any(c.weight_on < len(ends) - 3):  # the weight on a capsule not its neighbours
        return True
    if len(c.capsule_pairs) == 0:
        return False
    lo, hi = c.capsule_pairs.min(axis=1), c.capsule_pairs.max(axis=1)
    return bool(np.any((lo < near[0]) & (hi > near[-1])))


def _turns(polar: list[tuple[float, float]], contact_s: float) -> tuple[float, float]:
    """(turns of the weight since contact, time from contact to its last full turn)."""
    if len(polar) < 2:
        return 0.0, math.nan
    t, a = np.array(polar).T
    turned = np.abs(np.unwrap(a) - a[0]) / (2.0 * math.pi)
    if turned.max() < 1.0:
        return float(turned[-1]), math.nan
    whole = np.flatnonzero(turned >= math.floor(turned.max()))
    return float(turned[-1]), float(t[whole[0]] - contact_s)


class _ApproachSteps:
    """The approach's physics step (docs/twin.md): ``twin.coarse_timestep_s`` while the
    rope swings free (its constraints, the sub-chains' junctions alone, solved by
    ``twin.free_solver``), ``twin.impact_timestep_s`` from the moment it comes within
    ``twin.approach_reach_m`` of the branch until ``twin.impact_s`` after its first touch
    (the slap of the first contact), then ``twin.timestep_s``."""

    FREE, IMPACT, CONTACT = range(3)

    def __init__(self, f: Flight) -> None:
        self.f, self.tw = f, f.sc.twin
        self.state = self.FREE
        f.set_timestep(self.tw.coarse_timestep_s)
        f.sim.set_solver(self.tw.free_solver)

    def update(self, contact_s: float) -> None:
        f, tw = self.f, self.tw
        if self.state == self.FREE and f.sim.rope_reach_m() < tw.approach_reach_m:
            self.state = self.IMPACT
            f.set_timestep(tw.impact_timestep_s)
            f.sim.set_solver("newton")
            f.sim.set_speculative(True)
        elif self.state == self.IMPACT and f.sim.time_s >= contact_s + tw.impact_s:
            self.end()  # contact_s is nan until the first touch: the comparison is False

    def end(self) -> None:
        if self.state != self.CONTACT:
            self.state = self.CONTACT
            self.f.set_timestep(self.tw.timestep_s)

    def done(self) -> None:
        """The wrap hover ended: the contact step, Newton, no more speculative contacts."""
        self.end()
        self.f.sim.set_solver("newton")
        self.f.sim.set_speculative(False)


def fly_approach(f: Flight, track: Track, t_end_s: float, wraps_to_hold: float) -> ApproachResult:
    """Fly ``track`` until ``t_end_s`` (the end of the wrap hover) and measure the wrap.

    The kit's weight is fed forward until the rope touches the branch; then the branch
    carries it and the loop's feedback takes the tether's pull. Fewer turns wound than
    ``wraps_to_hold`` (the capstan's) ends the run: ``self_strike`` after a strike, else
    ``no_wrap``.
    """
    sim, sc = f.sim, f.sc
    kit = (0.0, 0.0, sc.tether.kit_mass_kg * sc.world.gravity_mps2 / sc.drone.mass_kg)
    contact, strikes, polar = math.nan, 0, []
    steps = _ApproachSteps(f)
    while sim.time_s < t_end_s - 0.5 * f.tick_s:
        phase = Phase.APPROACH if math.isnan(contact) else Phase.WRAP
        f.rec.sample(sim, phase, track.at(sim.time_s)[0], float(np.sum(sim.d.ctrl)))
        f.check_penetration()
        if not math.isnan(contact):
            w = sim.weight_pos()
            polar.append((sim.time_s, math.atan2(w[2], w[1])))
            strikes += _sides_touching(sim.contacts(), sim.rope_ends(), sim.rc_m)
        for _ in range(f.ticks_per_sample):
            if sim.time_s >= t_end_s - 0.5 * f.tick_s:
                break
            steps.update(contact)
            if not _position_tick(f, track, kit if math.isnan(contact) else (0.0, 0.0, 0.0)):
                return ApproachResult(Outcome.UNSTABLE, contact, 0.0, math.nan, 0.0, strikes)
            hit = f.drone_strike()
            if hit is not None:
                return ApproachResult(hit, contact, 0.0, math.nan, 0.0, strikes)
            if math.isnan(contact) and sim.touch_counts()[1] > 0 and sim.contacts().rope_on_branch:
                contact = sim.time_s
    steps.done()
    wound = sim.wound_turns()
    wraps, wrap_time = _turns(polar, contact)
    outcome = None
    if math.isnan(contact) or wound < wraps_to_hold:
        outcome = Outcome.SELF_STRIKE if strikes else Outcome.NO_WRAP
    return ApproachResult(outcome, contact, wraps, wrap_time, wound, strikes)


def fly_to_flip(f: Flight, track: Track, until_s: float | None = None) -> Outcome | None:
    """Fly ``track`` (round the branch to the flip start and the hold there) to its end (or
    ``until_s``), at ``twin.coarse_timestep_s`` (the wound rope rolls on and off the branch
    slowly)."""
    sim = f.sim
    f.set_timestep(f.sc.twin.coarse_timestep_s)
    end = track.end_s if until_s is None else until_s
    while sim.time_s < end - 0.5 * f.tick_s:
        f.rec.sample(sim, Phase.TO_FLIP, track.at(sim.time_s)[0], float(np.sum(sim.d.ctrl)))
        f.check_penetration()
        for _ in range(f.ticks_per_sample):
            if sim.time_s >= end - 0.5 * f.tick_s:
                break
            if not _position_tick(f, track, (0.0, 0.0, 0.0)):
                return Outcome.UNSTABLE
            hit = f.drone_strike()
            if hit is not None:
                return hit
    return None


# ---------------------------------------------------------------------------- flip


class SlipProbe:
    """The wound rope sliding round the branch, measured at the capsule in the middle of the
    run lying on it when the probe is made: it keeps its polar angle while the rope holds;
    rope slid over the surface turns it by slid / r. (The weight's height or reach would
    also move with the short free end's swing, and the leaving point moves as the drone
    swings.)"""

    def __init__(self, sim: TwinSim) -> None:
        self.sim = sim
        on = np.flatnonzero(rope.on_branch(sim.rope_ends(), sim.rc_m))
        tm = sim.tm
        self.body = int(tm.segment_bodies[on[on.size // 2]]) if on.size else int(tm.weight_body)
        self._turned = 0.0
        self._last = self._angle()

    def _angle(self) -> float:
        p = self.sim.d.xpos[self.body]
        return math.atan2(p[2], p[1])

    def slid_m(self) -> float:
        """Rope slid round the branch since the probe was made [m] (call it often: it
        unwraps the angle)."""
        a = self._angle()
        self._turned += (a - self._last + math.pi) % (2.0 * math.pi) - math.pi
        self._last = a
        return abs(self._turned) * self.sim.rc_m


@dataclass(frozen=True)
class FlipResult:
    """The flip, from the flip start to the disarm (§III-B)."""

    outcome: Outcome | None  # None: disarmed, the hang follows
    disarm_time_s: float  # since the flip started; nan when never
    energy_j: float  # electrical energy of the flip until the disarm (or the end)
    roll_setpoint_rad: float  # the last roll set-point


def _observation(f: Flight, core, roll: float) -> np.ndarray:
    """The flip MDP's observation (§III-B): position relative to the branch with its noise,
    the roll, the velocity; clipped to the MDP's bounds."""
    pos, vel, _, _ = f.sim.drone()
    rel = np.asarray(pos[1:]) + f.sc.flip.position_noise_std_m * f.rng.standard_normal(2)
    return rules.observation(
        rel[None], [roll], np.asarray(vel[1:])[None], core.obs_low, core.obs_high
    )


def rest_target(f: Flight, core) -> np.ndarray:
    """(2,) the flip MDP's rest point (y, z) for the rope the drone has now: the MDP's rope
    budget of its tether point (:func:`~tetherperch.flip.dynamics.make_state`), hung from the
    branch's +y side (:func:`~tetherperch.flip.dynamics.rest_position`)."""
    pos, _, rot, _ = f.sim.drone()
    state = make_state(core.params, [[pos[1], pos[2]]], roll_rad=[roll_rad(rot)])
    return rest_position(core.params, state.rope_budget_m)[0]


def _arrived(f: Flight, core, target: np.ndarray, roll: float) -> bool:
    """The MDP's disarm test (§III-B): near its rest point, roll near pi, slow."""
    pos, vel, _, _ = f.sim.drone()
    d = rules.distance_m(np.asarray(pos[1:])[None], target)
    speed = math.sqrt(vel[0] ** 2 + vel[1] ** 2 + vel[2] ** 2)  # the twin's whole speed
    return bool(rules.arrived(core.params, d, roll, speed)[0])


def fly_flip(
    f: Flight,
    command: Callable[[np.ndarray], float] | FlipSchedule,
    probe: SlipProbe,
    slide_limit_m: float,
) -> FlipResult:
    """Flip from the drone held at the flip start until the disarm test: the MDP's, against
    the rest point of the rope the drone has at the start (:func:`rest_target`).

    Args:
        f: the run's flight.
        command: the controller (``obs (1, 5) -> action (1, 1)`` in [-1, 1]; its ``reset``
            is called), or a :class:`FlipSchedule` flown open loop that disarms when its
            rows end (the replay of a flight plan's flip rows).
        probe: measures the wound rope's slide.
        slide_limit_m: how far it may slide during the flip before it is a slip: the first
            pull of the swing under settles the turns by a few centimetres, and a wrap holds
            while what stays wound is at least what the capstan needs (the callers pass
            that; at least ``twin.slip_tolerance_m``).
    """
    from tetherperch.flip.env import FlipCore
    from tetherperch.kit.energy import electrical_power_w

    sim, fl = f.sim, f.sc.flip
    f.set_timestep(f.sc.twin.timestep_s)
    core = FlipCore(f.sc, 1)
    target = rest_target(f, core)
    schedule = command if isinstance(command, FlipSchedule) else None
    if schedule is None and hasattr(command, "reset"):
        command.reset(1)
    limit = max(f.sc.twin.slip_tolerance_m, slide_limit_m)
    setpoint, thrust = 0.0, fl.thrust_fraction * f.params.max_thrust_n
    roll = _RollUnwrap(sim)
    thrusts: list[float] = []
    t0 = sim.time_s

    def end(outcome: Outcome | None, disarmed: bool) -> FlipResult:
        e = float(np.sum(electrical_power_w(np.asarray(thrusts), f.sc))) * f.tick_s
        return FlipResult(outcome, sim.time_s - t0 if disarmed else math.nan, e, setpoint)

    for k in range(round(fl.t_max_s * fl.control_rate_hz)):
        if schedule is not None:
            if k >= schedule.thrust_n.size:  # the plan's disarm row, or no disarm at all
                return end(None, True) if schedule.disarms else end(Outcome.NO_DISARM, False)
            setpoint, thrust = float(schedule.roll_setpoint_rad[k]), float(schedule.thrust_n[k])
        else:
            controller = cast(Callable[[np.ndarray], np.ndarray], command)  # not a schedule
            action = np.asarray(controller(_observation(f, core, roll.now))).reshape(-1)[0]
            step = float(rules.roll_step_rad(core.params, action))
            setpoint = float(next_setpoint(np.array(setpoint), np.array(step)))
        f.rec.sample(sim, Phase.FLIP, None, thrust, setpoint)
        goal = roll_rot(setpoint)
        for _ in range(f.ticks_per_sample):
            _, _, rot, omega = sim.drone()
            u = attitude_thrusts(f.params, rot, omega, goal, thrust)
            sim.set_thrusts(u)
            thrusts.append(sum(u))
            if not sim.step(f.steps_per_tick):
                return end(Outcome.UNSTABLE, False)
            hit = f.drone_strike()
            if hit is not None:
                return end(hit, False)
            if probe.slid_m() > limit:
                return end(Outcome.SLIP, False)  # the drone side pulls the rope round
        roll.update()
        f.check_penetration()
        if schedule is None and _arrived(f, core, target, roll.now):
            return end(None, True)
    return end(Outcome.NO_DISARM, False)


class _RollUnwrap:
    """The drone's roll, unwrapped from the flip's start (the MDP observes it so)."""

    def __init__(self, sim: TwinSim) -> None:
        self.sim = sim
        self._raw = roll_rad(sim.drone()[2])
        self.now = self._raw

    def update(self) -> float:
        r = roll_rad(self.sim.drone()[2])
        self.now += (r - self._raw + math.pi) % (2.0 * math.pi) - math.pi
        self._raw = r
        return self.now


@dataclass(frozen=True)
class HangResult:
    """The hang after the disarm (§V-D)."""

    outcome: Outcome  # perched, slip or unstable
    slid_m: float  # rope slid round the branch over the hang's second half


def hang(f: Flight, probe: SlipProbe, setpoint_rad: float = math.nan) -> HangResult:
    """Thrust off for ``twin.hang_s``; a slide of more than ``twin.slip_tolerance_m`` over its
    second half is a slip. It flies at ``twin.timestep_s``: with the wound rope's short capsules
    a hang at ``twin.coarse_timestep_s`` diverged (1 of 100 in-plane missions, docs/twin.md).
    ``setpoint_rad``: the flip's last roll set-point, recorded on."""
    sim, tw = f.sim, f.sc.twin
    f.set_timestep(tw.timestep_s)
    sim.set_thrusts(0.0)
    samples = round(tw.hang_s / f.sample_s)
    ref = 0.0
    for i in range(samples):
        if i == samples // 2:
            ref = probe.slid_m()
        f.rec.sample(sim, Phase.HANG, None, 0.0, setpoint_rad)
        for _ in range(f.ticks_per_sample):
            if not sim.step(f.steps_per_tick):
                return HangResult(Outcome.UNSTABLE, math.nan)
            probe.slid_m()  # keeps the probe's angle unwrapped
    f.check_penetration()
    slid = abs(probe.slid_m() - ref)
    return HangResult(Outcome.SLIP if slid > tw.slip_tolerance_m else Outcome.PERCHED, slid)
