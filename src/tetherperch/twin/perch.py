"""The mission's last phases alone: flip start -> flip -> disarm -> hang (§III-B, §V-D).

The tether starts wrapped on the branch as the wrap phase leaves it (§III-A,
:func:`~tetherperch.twin.rope.wrapped_rope_nodes`): from the tether point it runs level to
the bottom of the branch, winds counter-clockwise seen from +x (the weight's sense of
rotation when it swung under and over the branch) on a helix whose turns lie side by side
along x, and leaves the branch's -y side with the weight hanging below. The drone holds its
position at the flip MDP's start (the tether point level with the branch's bottom, L_free
beside it) for a moment, then flies the flip and the hang of twin/phases.py with the
controller under test and the MDP's disarm test (near the MDP's rest point for the rope the
drone has, roll near pi, slow). Outcomes: :data:`~tetherperch.twin.outcome.PERCH_OUTCOMES`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario
from tetherperch.twin.batch import map_seeds
from tetherperch.twin.control import control_params
from tetherperch.twin.model import TwinModel, build_model
from tetherperch.twin.outcome import PERCH_OUTCOMES, Outcome
from tetherperch.twin.phases import Flight, SlipProbe, Track, fly_flip, fly_to_flip, hang
from tetherperch.twin.recorder import Recorder, Series
from tetherperch.twin.rope import spare_wrap_m, wrapped_rope_nodes

__all__ = [
    "PERCH_OUTCOMES",
    "PerchRun",
    "perch_batch",
    "perch_run",
    "wrapped_rope_nodes",
]


@dataclass(frozen=True)
class PerchRun:
    """One flip-and-hang in the twin; ``series`` sampled at ``flip.control_rate_hz``."""

    outcome: Outcome
    wrap_angle_rad: float  # rope wound on the branch at the start
    disarm_time_s: float  # since the flip started; nan when never disarmed
    energy_j: float  # electrical energy of the flip until disarm (or t_max)
    max_penetration_m: float  # deepest capsule centre inside the branch (<= 0: none)
    sim_s: float  # simulated time, the settle at the start included
    wall_s: float
    series: Series

    flip_start_s: float  # time the flip started (after the settle)

    @property
    def t_s(self) -> np.ndarray:
        """(T,) time of each sample since the flip started (the settle before it < 0)."""
        return self.series.t_s - self.flip_start_s


def _hold_track(sc: Scenario, at_m: np.ndarray, settle_s: float) -> Track:
    rows = max(1, round(settle_s * sc.control.rate_hz))
    still = np.zeros((rows, 3))
    return Track(np.tile(at_m, (rows, 1)), still, still, sc.control.rate_hz)


def perch_run(
    sc: Scenario,
    controller,
    *,
    seed: int = 0,
    settle_s: float = 0.5,
    tm: TwinModel | None = None,
) -> PerchRun:
    """Fly the flip from the wrapped start in the twin, disarm, hang; classify the outcome.

    Args:
        sc: the Scenario (flip: rates, thrust, disarm test, noise, start scatter; twin:
            model, ``hang_s``, ``slip_tolerance_m``; control: gains).
        controller: a flip controller, ``obs (1, 5) -> action (1, 1)`` in [-1, 1] (with an
            optional ``reset(n)``), e.g. ``BaselineController.from_scenario(sc)``.
        seed: draws the start scatter (where the drone holds its start point, as in the
            flip MDP) and the position noise.
        settle_s: hold at the flip start before the flip, so that the contacts settle.
        tm: a model built by ``build_model(sc)`` to reuse.
    """
    from tetherperch.twin.sim import TwinSim

    t_wall = time.perf_counter()
    rng = np.random.default_rng(seed)
    nodes, phi = wrapped_rope_nodes(sc)
    start = nodes[0] + np.array([0.0, 0.0, sc.drone.attach_offset_m])
    sim = TwinSim(sc, tm or build_model(sc))
    sim.place(start, nodes)
    f = Flight(sim, sc, control_params(sc), Recorder(), rng)
    held = start.copy()
    held[1:] += sc.flip.start_position_jitter_m * rng.standard_normal(2)
    outcome = fly_to_flip(f, _hold_track(sc, held, settle_s))
    flip, t_flip = None, sim.time_s
    if outcome is None:
        probe = SlipProbe(sim)
        flip = fly_flip(f, controller, probe, spare_wrap_m(sc, phi / (2 * math.pi)))
        outcome = flip.outcome
        if outcome is None:
            outcome = hang(f, probe, flip.roll_setpoint_rad).outcome
    return PerchRun(
        outcome=Outcome(outcome),
        wrap_angle_rad=phi,
        disarm_time_s=flip.disarm_time_s if flip else math.nan,
        energy_j=flip.energy_j if flip else 0.0,
        max_penetration_m=f.max_penetration_m,
        sim_s=sim.time_s,
        wall_s=time.perf_counter() - t_wall,
        series=f.rec.series(sim.m.nq, len(sim.tm.segment_bodies) + 1),
        flip_start_s=t_flip,
    )


def _one(sc: Scenario, controller: str, keep: bool, seed: int) -> dict:
    from tetherperch.flip.controllers import make_controller

    run = perch_run(sc, make_controller(controller, sc), seed=seed)
    return {
        "seed": seed,
        "outcome": str(run.outcome),
        "disarm_time_s": run.disarm_time_s,
        "energy_j": run.energy_j,
        "sim_s": run.sim_s,
        "wall_s": run.wall_s,
    }


def perch_batch(
    sc: Scenario, seeds: list[int], *, controller: str = "baseline", jobs: int = 1
) -> list[dict]:
    """:func:`perch_run` for each seed, in ``jobs`` processes
    (:func:`~tetherperch.twin.batch.map_seeds`); one dict per run, seed order: seed, outcome,
    disarm_time_s, energy_j, sim_s, wall_s (the keys of
    :func:`~tetherperch.twin.mission.mission_row` where they share a meaning)."""
    return map_seeds(_one, seeds, args=(sc, controller), jobs=jobs)
