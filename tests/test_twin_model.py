"""The twin's model: built from the Scenario with MjSpec, loads back from its MJCF, carries the
Scenario's numbers, and lays the rope where it is told (both rope models)."""

from __future__ import annotations

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from tetherperch.config import ConfigError, load_scenario
from tetherperch.twin.model import (
    RopeModel,
    build_model,
    mjcf,
    pose_rope,
    rotor_positions,
    set_rope_velocity,
    subchain_starts,
    write_mjcf,
)

ROPES = ("subchains", "chain")


@pytest.fixture(scope="module")
def sc():
    return load_scenario("paper")


@pytest.fixture(scope="module", params=ROPES)
def rope_sc(request, sc):
    return sc.with_values(twin={"rope_model": request.param})


@pytest.fixture(scope="module")
def tm(rope_sc):
    return build_model(rope_sc)


def _rope_mass(tm) -> float:
    return float(tm.model.body_mass[tm.segment_bodies].sum())


def test_import_tetherperch_does_not_import_mujoco():
    code = "import sys, tetherperch, tetherperch.config; print('mujoco' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_masses_equal_the_scenario(rope_sc, tm):
    m, t, d = tm.model, rope_sc.tether, rope_sc.drone
    assert m.body_mass[tm.drone_body] == pytest.approx(d.mass_kg, rel=1e-9)
    assert m.body_mass[tm.weight_body] == pytest.approx(t.weight_mass_kg, rel=1e-9)
    assert _rope_mass(tm) == pytest.approx(t.linear_density_kg_m * t.length_m, rel=1e-9)
    assert m.body_mass.sum() == pytest.approx(d.mass_kg + t.kit_mass_kg, rel=1e-9)
    np.testing.assert_allclose(
        m.body_inertia[tm.drone_body],
        [d.inertia_xx_kg_m2, d.inertia_yy_kg_m2, d.inertia_zz_kg_m2],
        rtol=1e-9,
    )


def test_rope_length_radius_options_and_gravity(rope_sc, tm):
    m, d = tm.model, mujoco.MjData(tm.model)
    mujoco.mj_forward(m, d)
    tw = rope_sc.twin
    assert len(tm.segment_bodies) == tw.segments
    attach = d.xpos[tm.segment_bodies[0]]
    tip = d.xpos[tm.weight_body]
    assert np.linalg.norm(tip - attach) == pytest.approx(rope_sc.tether.length_m, rel=1e-9)
    assert attach[2] == pytest.approx(d.xpos[tm.drone_body][2] - rope_sc.drone.attach_offset_m)
    np.testing.assert_allclose(m.geom_size[tm.segment_geoms, 0], rope_sc.tether.radius_m)
    assert m.geom_size[tm.weight_geom, 0] == pytest.approx(rope_sc.tether.weight_radius_m)
    assert m.geom_size[tm.branch_geom, 0] == pytest.approx(rope_sc.branch.radius_m)
    assert m.opt.gravity[2] == pytest.approx(-rope_sc.world.gravity_mps2)
    assert m.opt.timestep == pytest.approx(tw.timestep_s)
    assert m.opt.noslip_iterations == tw.noslip_iterations
    assert m.opt.impratio == pytest.approx(tw.impratio)
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    np.testing.assert_allclose(m.geom_solref[tm.segment_geoms, 0], tw.contact_timeconst_s)
    # each capsule as long as its share of the rope; bending of a rod (EI / l, c / l) and
    # the armature on every capsule's joint
    lengths = tm.segment_lengths_m
    np.testing.assert_allclose(2.0 * m.geom_size[tm.segment_geoms, 1], lengths, rtol=1e-9)
    ball = np.array([m.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL for j in tm.segment_joints])
    np.testing.assert_allclose(
        m.jnt_stiffness[tm.segment_joints[ball]],
        rope_sc.tether.bending_stiffness_n_m2 / lengths[ball],
    )
    np.testing.assert_allclose(m.dof_armature[tm.rope_dofs], tw.rope_armature_kg_m2)
    # the branch lies along the world x axis through the origin
    np.testing.assert_allclose(d.geom_xpos[tm.branch_geom], 0.0, atol=1e-12)


def test_subchains_are_joined_end_to_end_and_the_junction_pairs_excluded(sc):
    tm = build_model(sc)
    m = tm.model
    starts = subchain_starts(sc)
    assert tm.rope_model is RopeModel.SUBCHAINS
    assert starts == list(range(0, sc.twin.segments, sc.twin.subchain_segments))
    free = [
        i for i, j in enumerate(tm.segment_joints) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
    ]
    assert free == starts[1:]  # every sub-chain but the first (it hangs from the drone)
    assert m.neq == len(starts) - 1 and np.all(m.eq_type == mujoco.mjtEq.mjEQ_CONNECT)
    assert m.nexclude == len(starts)  # the junctions, and the drone with its first capsule
    # each junction joins the end of the capsule before to the top of the next
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    for e, i in enumerate(starts[1:]):
        b1, b2 = m.eq_obj1id[e], m.eq_obj2id[e]
        assert (b1, b2) == (tm.segment_bodies[i - 1], tm.segment_bodies[i])
        end1 = d.xpos[b1] + d.xmat[b1].reshape(3, 3) @ m.eq_data[e, :3]
        assert np.linalg.norm(end1 - d.xpos[b2]) < 1e-9
        assert m.eq_data[e, 2] == pytest.approx(-tm.segment_lengths_m[i - 1])
    # the serial chain nests every capsule under the drone
    chain = build_model(sc.with_values(twin={"rope_model": "chain"}))
    assert chain.model.neq == 0
    assert chain.model.nv == 6 + 3 * sc.twin.segments
    assert m.nv == 6 + 3 * sc.twin.segments + 3 * (len(starts) - 1)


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


def test_full_thrust_lifts_the_whole_kit_by_newtons_second_law(rope_sc, tm):
    """Full thrust for 0.1 s: the centre of mass of drone, rope and weight gains
    (F / M - g) t, whatever the rope does inside (no other external force)."""
    m, d = tm.model, mujoco.MjData(tm.model)
    d.ctrl[:] = rope_sc.drone.max_thrust_per_rotor_n
    steps = round(0.1 / m.opt.timestep)
    for _ in range(steps):
        mujoco.mj_step(m, d)
    mujoco.mj_forward(m, d)
    mujoco.mj_subtreeVel(m, d)  # computed on request only
    total = m.body_mass.sum()
    want = (
        (rope_sc.drone.max_thrust_n / total - rope_sc.world.gravity_mps2) * steps * m.opt.timestep
    )
    # within the sub-chains' roots' armature (7 x 1e-5 kg of inertia that weighs nothing)
    assert d.subtree_linvel[0, 2] == pytest.approx(want, rel=1e-4)
    np.testing.assert_allclose(d.subtree_linvel[0, :2], 0.0, atol=1e-9)


def test_mjcf_follows_the_scenario(sc):
    other = sc.with_values(
        twin={"segments": 12, "subchain_segments": 5},
        tether={"length_m": 2.0},
        branch={"radius_m": 0.05},
    )
    tm = build_model(other)
    assert len(tm.segment_bodies) == 12
    assert tm.segment_lengths_m.sum() == pytest.approx(2.0)
    assert tm.model.geom_size[tm.branch_geom, 0] == pytest.approx(0.05)
    assert tm.model.neq == 2  # sub-chains of 5, 5 and 2 capsules


@pytest.mark.parametrize("rope", ROPES)
def test_written_file_loads_the_same_model(sc, tmp_path, rope):
    s = sc.with_values(twin={"rope_model": rope})
    path = write_mjcf(s, tmp_path / "twin.xml")
    m = mujoco.MjModel.from_xml_path(str(path))
    ref = build_model(s).model
    assert (m.nbody, m.nv, m.neq, m.nexclude, m.nsensor) == (
        ref.nbody,
        ref.nv,
        ref.neq,
        ref.nexclude,
        ref.nsensor,
    )
    for name in ("body_mass", "body_inertia", "body_ipos", "geom_size", "geom_friction"):
        np.testing.assert_allclose(getattr(m, name), getattr(ref, name), rtol=1e-5, atol=1e-9)
    assert "<composite" not in path.read_text()
    assert not list(tmp_path.glob(".*.tmp"))  # written atomically


def test_welded_drone_has_no_free_joint(sc):
    s = sc.with_values(twin={"rope_model": "chain"})
    tm = build_model(s, drone_free=False, drone_pos_m=(0.0, -1.0, 0.5))
    assert tm.free_dof == -1
    assert tm.model.nv == 3 * s.twin.segments


def test_odd_rotor_count_is_a_config_error(sc):
    with pytest.raises(ConfigError, match=r"drone\.rotor_count"):
        mjcf(sc.with_values(drone={"rotor_count": 3}))


def test_axial_compliance_needs_the_serial_chain(sc):
    with pytest.raises(ConfigError, match=r"twin\.rope_axial_stiffness_n.*rope_model = chain"):
        build_model(sc.with_values(twin={"rope_axial_stiffness_n": 300.0}))


def test_hanging_still_is_stable(rope_sc, tm):
    """Hover thrust on a hanging rope: 0.2 s without warnings or NaN, rope stays straight."""
    m, d = tm.model, mujoco.MjData(tm.model)
    total = m.body_mass.sum()
    d.ctrl[:] = total * rope_sc.world.gravity_mps2 / rope_sc.drone.rotor_count
    for _ in range(int(0.2 / m.opt.timestep)):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    assert d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0
    drop = d.xpos[tm.drone_body][2] - d.xpos[tm.weight_body][2]
    straight = rope_sc.tether.length_m + rope_sc.drone.attach_offset_m
    # the sub-chains' soft connect junctions each open a fraction of a millimetre under the
    # hanging load (docs/twin.md, the junction gap); the capsules themselves do not stretch
    junctions = len(subchain_starts(rope_sc)) - 1
    assert -1e-3 * straight <= drop - straight <= 1e-3 * straight + 0.3e-3 * junctions
    assert abs(d.qvel[tm.free_dof + 2]) < 0.05
    assert math.isfinite(float(d.qacc.sum()))


def test_pose_rope_lays_every_capsule_on_its_chord(rope_sc, tm):
    """Any polyline of segment-length chords: each capsule's ends land on its two nodes."""
    rng = np.random.default_rng(0)
    n = rope_sc.twin.segments
    dirs = rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    top = np.array([0.3, -1.0, 2.0])
    nodes = np.vstack([top, top + np.cumsum(tm.segment_lengths_m[:, None] * dirs, axis=0)])
    d = mujoco.MjData(tm.model)
    q = tm.free_qpos
    d.qpos[q : q + 3] = top + np.array([0.0, 0.0, rope_sc.drone.attach_offset_m])
    pose_rope(tm, d, nodes)
    mujoco.mj_kinematics(tm.model, d)
    ends = np.vstack([d.xpos[tm.segment_bodies], d.xpos[tm.weight_body]])
    np.testing.assert_allclose(ends, nodes, atol=1e-9)


def test_set_rope_velocity_gives_a_rigid_rotation(sc):
    """Every capsule turning at omega about a point: each top end moves at omega x r."""
    tm = build_model(sc, drone_free=False, drone_pos_m=(0.0, 0.0, 0.05))
    d = mujoco.MjData(tm.model)
    mujoco.mj_kinematics(tm.model, d)
    n = sc.twin.segments
    omega = np.zeros((n, 3))
    omega[:, 0] = 2.0  # about +x through the tether point (the origin)
    tops = d.xpos[tm.segment_bodies].copy()
    set_rope_velocity(tm, d, omega, np.cross(omega, tops))
    mujoco.mj_forward(tm.model, d)
    vel = np.zeros(6)
    for b, w in zip(tm.segment_bodies, omega, strict=True):
        mujoco.mj_objectVelocity(tm.model, d, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
        np.testing.assert_allclose(vel[:3], w, atol=1e-9)  # angular, world frame
        # the linear velocity is given at the body's centre of mass
        np.testing.assert_allclose(vel[3:], np.cross(w, d.xipos[b]), atol=1e-9)


def test_axial_compliance_stretches_by_hookes_law(sc):
    """EA > 0 (serial chain): a chain hanging from a held drone is at rest when link i is
    stretched by T_i / (EA / l), T_i the weight below it (the weight and the capsules under
    it). Started there, it stays there; started unstretched, it is not at rest."""
    ea, n = 300.0, 20
    s2 = sc.with_values(
        twin={
            "segments": n,
            "rope_model": "chain",
            "rope_axial_stiffness_n": ea,
            "timestep_s": 0.0005,
            "coarse_timestep_s": 0.001,
            "contact_timeconst_s": 0.001,
        }
    )
    tm2 = build_model(s2, drone_free=False, drone_pos_m=(0.0, -2.0, 2.0))
    m = tm2.model
    # a welded drone belongs to the world body, so MuJoCo's parent-child filter does not
    # keep the first capsule (its top inside the 6 cm hub) off the hub: switch the hub off
    m.geom_contype[tm2.hub_geom] = m.geom_conaffinity[tm2.hub_geom] = 0
    slides = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE]
    t = s2.tether
    seg = tm2.segment_lengths_m
    below = np.cumsum(seg[::-1])[::-1]  # rope from each link down to the weight
    tension = (t.weight_mass_kg + below * t.linear_density_kg_m) * s2.world.gravity_mps2
    stretch = tension / (ea / seg)  # (n,) per link [m]
    assert len(slides) == n and m.jnt_stiffness[slides[0]] == pytest.approx(ea / seg[0])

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
