"""The running twin (twin/sim.py) and the phases' shared parts (twin/phases.py): contact
events from ropes laid where the answer is known, the physics steps of the approach, and the
time constants that follow the step."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from tetherperch.config import load_scenario
from tetherperch.twin.control import control_params
from tetherperch.twin.model import build_model, rotor_positions
from tetherperch.twin.outcome import Outcome
from tetherperch.twin.phases import Flight, _ApproachSteps
from tetherperch.twin.recorder import Recorder
from tetherperch.twin.rope import wrapped_rope_nodes
from tetherperch.twin.sim import TwinSim

SC = load_scenario("paper")


@pytest.fixture(scope="module")
def tm():
    return build_model(SC)


def _rope_to(sim: TwinSim, drone_pos: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Nodes of a rope from the tether point out to a far corner and back to ``target``
    (its full length), capsule ends at the rope's own lengths."""
    lengths = sim.tm.segment_lengths_m
    total = lengths.sum()
    p0 = drone_pos - [0.0, 0.0, SC.drone.attach_offset_m]
    mid, d = 0.5 * (p0 + target), np.linalg.norm(target - p0)
    h = math.sqrt(max((0.5 * total) ** 2 - (0.5 * d) ** 2, 0.0))
    corner = mid + h * np.array([0.0, -1.0, 0.0])
    s = np.concatenate([[0.0], np.cumsum(lengths)])
    leg = np.linalg.norm(corner - p0)
    out = np.where(
        (s <= leg)[:, None],
        p0 + np.outer(s / leg, corner - p0),
        corner + np.outer((s - leg) / (total - leg), target - corner),
    )
    return out


def test_the_weight_on_a_rotor_is_a_propeller_strike(tm):
    sim = TwinSim(SC, tm)
    drone = np.array([0.0, -1.0, 1.0])
    rotor = drone + rotor_positions(SC)[0]
    sim.place(drone, _rope_to(sim, drone, rotor))
    sim.step()
    c = sim.contacts()
    assert c.rotor_on_rope and not c.drone_on_branch and not c.rope_on_branch
    assert sim.touch_counts()[0] >= 1.0  # the drone's contact counter saw it
    f = Flight(sim, SC, control_params(SC), Recorder(), np.random.default_rng(0))
    assert f.drone_strike() is Outcome.PROPELLER_STRIKE


def test_a_rotor_on_the_branch_is_a_branch_strike(tm):
    sim = TwinSim(SC, tm)
    # rotor 0 sits (+0.16, +0.16) off the centre: put its disc on the branch's top
    drone = np.array([-0.16, -0.16, SC.branch.radius_m - SC.drone.rotor_plane_height_m])
    sim.place(drone)  # the rope hangs straight down beside the branch
    sim.step()
    c = sim.contacts()
    assert c.drone_on_branch and not c.rotor_on_rope
    f = Flight(sim, SC, control_params(SC), Recorder(), np.random.default_rng(0))
    assert f.drone_strike() is Outcome.BRANCH_STRIKE


def test_the_wound_rope_is_on_the_branch_and_nothing_strikes(tm):
    sim = TwinSim(SC, tm)
    nodes, _ = wrapped_rope_nodes(SC)
    sim.place(nodes[0] + [0.0, 0.0, SC.drone.attach_offset_m], nodes)
    for _ in range(40):  # laid 1 mm clear, the rope settles onto the branch
        sim.step(5)
        c = sim.contacts()
        if c.rope_on_branch:
            break
    assert c.rope_on_branch and not c.drone_on_branch and not c.rotor_on_rope
    assert sim.touch_counts()[1] >= 1.0 and sim.touch_counts()[0] == 0.0
    f = Flight(sim, SC, control_params(SC), Recorder(), np.random.default_rng(0))
    assert f.drone_strike() is None


def test_the_contact_time_constant_follows_the_step(tm):
    """Two steps at every step (twin.contact_timeconst_s at twin.timestep_s)."""
    sim = TwinSim(SC, tm)
    ratio = SC.twin.contact_timeconst_s / SC.twin.timestep_s
    for dt in (SC.twin.coarse_timestep_s, SC.twin.impact_timestep_s, SC.twin.timestep_s):
        sim.set_timestep(dt)
        assert sim.m.opt.timestep == dt and sim.timestep_s == dt
        np.testing.assert_allclose(sim.m.geom_solref[:, 0], ratio * dt)
        np.testing.assert_allclose(sim.m.eq_solref[:, 0], ratio * dt)


def test_the_approach_steps_coarse_then_fine_near_the_branch_then_contact(tm):
    """Coarse while the rope is far; the impact step once it comes within reach; the
    contact step ``impact_s`` after the first touch; the control tick keeps its length."""
    tw = SC.twin
    sim = TwinSim(SC, tm)
    f = Flight(sim, SC, control_params(SC), Recorder(), np.random.default_rng(0))
    sim.place(np.array([0.0, -1.0, 2.0]))  # the rope hangs 1 m beside the branch
    steps = _ApproachSteps(f)
    tick = f.tick_s
    assert sim.timestep_s == tw.coarse_timestep_s and steps.state == steps.FREE
    steps.update(math.nan)
    assert steps.state == steps.FREE
    reach = tw.approach_reach_m
    sim.place(np.array([0.0, -(SC.branch.radius_m + 0.5 * reach), 1.0]))  # beside it
    steps.update(math.nan)
    assert steps.state == steps.IMPACT and sim.timestep_s == tw.impact_timestep_s
    assert f.tick_s == pytest.approx(tick) and f.steps_per_tick * sim.timestep_s == pytest.approx(
        tick
    )
    steps.update(sim.time_s - 0.5 * tw.impact_s)  # touched, not long ago
    assert steps.state == steps.IMPACT
    steps.update(sim.time_s - tw.impact_s)
    assert steps.state == steps.CONTACT and sim.timestep_s == tw.timestep_s
