"""The twin's MJCF: generated from the Scenario, loads, and carries the Scenario's numbers."""

from __future__ import annotations

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from tetherperch.config import ConfigError, load_scenario
from tetherperch.twin.model import build_model, mjcf, rotor_positions, write_mjcf


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


@pytest.fixture(scope="module")
def tm(sc):
    return build_model(sc)


def test_import_tetherperch_does_not_import_mujoco():
    code = "import sys, tetherperch, tetherperch.config; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_masses_equal_the_scenario(sc, tm):
    m = tm.model
    assert m.body_mass[tm.drone_body] == pytest.approx(sc.drone.mass_kg, rel=1e-9)
    assert m.body_mass[tm.weight_body] == pytest.approx(sc.tether.weight_mass_kg, rel=1e-9)
    rope = m.body_mass[tm.segment_bodies].sum()
    assert rope == pytest.approx(sc.tether.linear_density_kg_m * sc.tether.length_m, rel=1e-9)
    total = m.body_subtreemass[tm.drone_body]
    assert total == pytest.approx(sc.drone.mass_kg + sc.tether.kit_mass_kg, rel=1e-9)
    inertia = m.body_inertia[tm.drone_body]
    d = sc.drone
    np.testing.assert_allclose(
        inertia, [d.inertia_xx_kg_m2, d.inertia_yy_kg_m2, d.inertia_zz_kg_m2], rtol=1e-9
    )


def test_rope_length_radius_and_gravity(sc, tm):
    m, d = tm.model, mujoco.MjData(tm.model)
    mujoco.mj_forward(m, d)
    assert len(tm.segment_bodies) == sc.twin.segments
    attach = d.xpos[tm.segment_bodies[0]]
    tip = d.xpos[tm.weight_body]
    assert np.linalg.norm(tip - attach) == pytest.approx(sc.tether.length_m, rel=1e-9)
    assert attach[2] == pytest.approx(d.xpos[tm.drone_body][2] - sc.drone.attach_offset_m)
    np.testing.assert_allclose(m.geom_size[tm.segment_geoms, 0], sc.tether.radius_m)
    assert m.geom_size[tm.weight_geom, 0] == pytest.approx(sc.tether.weight_radius_m)
    assert m.geom_size[tm.branch_geom, 0] == pytest.approx(sc.branch.radius_m)
    assert m.opt.gravity[2] == pytest.approx(-sc.world.gravity_mps2)
    assert m.opt.timestep == pytest.approx(sc.twin.timestep_s)
    assert m.opt.noslip_iterations == sc.twin.noslip_iterations
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    # the branch lies along the world x axis through the origin
    np.testing.assert_allclose(d.geom_xpos[tm.branch_geom], 0.0, atol=1e-12)


def test_friction_and_rotors(sc, tm):
    m = tm.model
    mu = sc.tether.friction_coefficient
    assert m.geom_friction[tm.branch_geom, 0] == pytest.approx(mu)
    np.testing.assert_allclose(m.geom_friction[tm.segment_geoms, 0], mu)
    np.testing.assert_allclose(m.geom_size[tm.rotor_geoms, 0], sc.drone.rotor_radius_m)
    assert m.nu == sc.drone.rotor_count
    np.testing.assert_allclose(m.actuator_ctrlrange[:, 1], sc.drone.max_thrust_per_rotor_n)
    rotors = rotor_positions(sc)
    # motor-to-motor diagonal of Table I
    assert np.linalg.norm(rotors[0, :2] - rotors[2, :2]) == pytest.approx(sc.drone.diagonal_m)
    np.testing.assert_allclose(m.geom_pos[tm.rotor_geoms], rotors)


def test_full_thrust_lifts_the_drone_by_the_scenario_number(sc, tm):
    m, d = tm.model, mujoco.MjData(tm.model)
    d.ctrl[:] = sc.drone.max_thrust_per_rotor_n
    mujoco.mj_forward(m, d)
    total = m.body_subtreemass[tm.drone_body]
    want = sc.drone.max_thrust_n / total - sc.world.gravity_mps2
    # the rope hangs straight and rigid: drone, rope and weight accelerate as one
    assert d.qacc[tm.free_dof + 2] == pytest.approx(want, rel=1e-6)
    assert abs(d.qacc[tm.free_dof + 3 : tm.free_dof + 6]).max() < 1e-6  # no net torque


def test_mjcf_follows_the_scenario(sc):
    other = sc.with_values(
        twin={"segments": 12}, tether={"length_m": 2.0}, branch={"radius_m": 0.05}
    )
    tm = build_model(other)
    assert len(tm.segment_bodies) == 12
    assert tm.segment_length_m == pytest.approx(2.0 / 12)
    assert tm.model.geom_size[tm.branch_geom, 0] == pytest.approx(0.05)


def test_written_file_loads_the_same_model(sc, tmp_path):
    path = write_mjcf(sc, tmp_path / "twin.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    assert m.nbody == build_model(sc).model.nbody
    assert "<composite" not in path.read_text()


def test_welded_drone_has_no_free_joint(sc):
    tm = build_model(sc, drone_free=False, drone_pos_m=(0.0, -1.0, 0.5))
    assert tm.free_dof == -1
    assert tm.model.nv == 3 * sc.twin.segments


def test_odd_rotor_count_is_a_config_error(sc):
    with pytest.raises(ConfigError, match=r"drone\.rotor_count"):
        mjcf(sc.with_values(drone={"rotor_count": 3}))


def test_hanging_still_is_stable(sc, tm):
    """Hover thrust on a hanging rope: 0.2 s without warnings or NaN, rope stays straight."""
    m, d = tm.model, mujoco.MjData(tm.model)
    total = m.body_subtreemass[tm.drone_body]
    d.ctrl[:] = total * sc.world.gravity_mps2 / sc.drone.rotor_count
    for _ in range(int(0.2 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    assert d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    drop = d.xpos[tm.drone_body][2] - d.xpos[tm.weight_body][2]
    assert drop == pytest.approx(sc.tether.length_m + sc.drone.attach_offset_m, rel=1e-3)
    assert abs(d.qvel[tm.free_dof + 2]) < 0.05
    assert math.isfinite(float(d.qacc.sum()))


def test_inextensible_by_default_no_slide_joints(sc, tm):
    slides = [
        j for j in range(tm.model.njnt) if tm.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE
    ]
    assert sc.twin.rope_axial_stiffness_n == 0.0 and slides == []


def test_axial_compliance_stretches_by_hookes_law(sc):
    """EA > 0: a chain hanging from a held drone is at rest when link i is stretched by
    T_i / (EA / l), T_i the weight below it (the weight and the capsules under it). Started
    there, it stays there; started unstretched, it is not at rest."""
    ea, n = 300.0, 20
    s2 = sc.with_values(twin={"segments": n, "rope_axial_stiffness_n": ea})
    tm2 = build_model(s2, drone_free=False, drone_pos_m=(0.0, -2.0, 2.0))
    m = tm2.model
    # a welded drone belongs to the world body, so MuJoCo's parent-child filter does not
    # keep the first capsule (its top inside the 6 cm hub) off the hub: switch the hub off
    m.geom_contype[tm2.hub_geom] = m.geom_conaffinity[tm2.hub_geom] = 0
    slides = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
    t, g = s2.tether, s2.world.gravity_mps2
    seg = t.length_m / n
    tension = (t.weight_mass_kg + (n - np.arange(n)) * t.linear_density_kg_m * seg) * g
    stretch = tension / (ea / seg)  # (n,) per link [m]
    assert len(slides) == n and m.jnt_stiffness[slides[0]] == pytest.approx(ea / seg)

    def drift(start: np.ndarray) -> float:
        d = mujoco.MjData(m)
        for j, q in zip(slides, start, strict=True):
            d.qpos[m.jnt_qposadr[j]] = -q  # the slide axis is +z: stretching is negative
        for _ in range(1000):  # 0.5 s
            mujoco.mj_step(m, d)
        now = np.array([-d.qpos[m.jnt_qposadr[j]] for j in slides])
        return float(np.max(np.abs(now - start)))

    assert drift(stretch) < 0.02 * stretch.sum()
    assert drift(np.zeros(n)) > 0.3 * stretch.max()
