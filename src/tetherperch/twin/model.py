"""The MuJoCo twin's model: drone, rope, sensor weight and branch, built from a Scenario.

The model is written with MuJoCo's ``MjSpec`` from the :class:`~tetherperch.config.Scenario`
alone (DESIGN.md: one source for every constant):

- the drone (Table I): a free body with its mass and inertia, a hub sphere and four rotor
  discs that collide, one thrust actuator per rotor (thrust along the disc axis and its yaw
  reaction torque);
- the tether (§IV): ``twin.segments`` capsules from the tether point
  ``drone.attach_offset_m`` below the centre of mass, the sensor weight (a sphere centred on
  the rope's end) at its tip. ``twin.rope_model`` says how the capsules are joined:

  * ``subchains`` (the default): short ball-joint chains of ``twin.subchain_segments``
    capsules. The first hangs from the drone; every later one is a free body joined to the
    end of the one before by a ``connect`` equality. Each chain's mass matrix is small and
    dense, the model's is sparse: the cost per step grows about linearly with N.
  * ``chain``: one serial chain of ball joints nested under the drone. Its mass matrix is
    dense in 3 N + 6 dofs (cost about N^2 per step); it is kept for comparison
    (``benchmarks/twin.py``) and for the optional axial compliance
    (``twin.rope_axial_stiffness_n``).

  Every ball joint has the bending spring EI / l and damper c / l of a rod, and the armature
  ``twin.rope_armature_kg_m2`` (docs/twin.md). MuJoCo 4 dropped ``<composite type="cable">``;
  its 1-D flex replacement is bound to a far smaller step here (docs/twin.md).
- the branch (§V-A): a fixed cylinder along the world x axis through the origin.

Contacts: every capsule collides with the branch, with the other capsules (MuJoCo filters a
body and its parent, i.e. neighbours; the two capsules of a junction are excluded by hand),
with the weight and with the drone's hub and rotor discs. Rotor discs and hub are what the
mission reads as propeller and branch strikes.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tetherperch.config import ConfigError, Scenario

if TYPE_CHECKING:  # mujoco is an optional extra; imported only where a model is built
    import mujoco

__all__ = [
    "RopeModel",
    "TwinModel",
    "build_model",
    "build_spec",
    "mjcf",
    "pose_rope",
    "rotor_positions",
    "rotor_spin_signs",
    "segment_lengths_m",
    "set_rope_velocity",
    "subchain_starts",
    "write_mjcf",
]

#: Capsule friction triple: sliding from the Scenario; torsional/rolling as MuJoCo's defaults.
_TORSION, _ROLL = 0.005, 0.0001
#: Drawn-only arm thickness and rotor disc half-height [m] (scenery of the drone's shape).
_ARM_RADIUS_M, _DISC_HALF_HEIGHT_M = 0.008, 0.004


class RopeModel(StrEnum):
    """How the rope's capsules are joined (``twin.rope_model``)."""

    SUBCHAINS = "subchains"
    CHAIN = "chain"


def rotor_positions(sc: Scenario) -> np.ndarray:
    """Rotor centres in the body frame, shape (n_rotors, 3) [m].

    Quad-X layout (Pixhawk 4 default): the first arm at ``drone.arm_angle_rad`` from the roll
    axis, the others evenly around; discs ``drone.rotor_plane_height_m`` above the CoM.
    """
    d = sc.drone
    angles = d.arm_angle_rad + 2.0 * math.pi * np.arange(d.rotor_count) / d.rotor_count
    half = 0.5 * d.diagonal_m
    return np.stack(
        [
            half * np.cos(angles),
            half * np.sin(angles),
            np.full(angles.shape, d.rotor_plane_height_m),
        ],
        axis=1,
    )


def rotor_spin_signs(sc: Scenario) -> np.ndarray:
    """+1 / -1 per rotor: neighbours spin in opposite senses, shape (n_rotors,)."""
    return np.where(np.arange(sc.drone.rotor_count) % 2 == 0, 1.0, -1.0)


def segment_lengths_m(sc: Scenario) -> np.ndarray:
    """Capsule lengths (N,) [m], drone end first, summing to the tether's length: long on the
    drone's side, short over the share ``twin.wound_share`` of the tether from the weight's
    end (where it winds on the branch: short chords lie close to a cord's circle and hold its
    capsule friction, :func:`~tetherperch.physics.tether.polygon_friction_coefficient`),
    long / short = ``twin.segment_taper`` (1 or a share of 1: all equal). The long ones on the
    drone's side, which hangs straight, save dofs."""
    tw, length = sc.twin, sc.tether.length_m
    n, share, taper = tw.segments, tw.wound_share, tw.segment_taper
    short = length * (share + (1.0 - share) / taper) / n
    n_short = min(n - 1, max(1, round(share * length / short)))
    if share >= 1.0 or taper == 1.0 or n < 2:
        return np.full(n, length / n)
    n_long = n - n_short
    long_m, short_m = (1.0 - share) * length / n_long, share * length / n_short
    return np.concatenate([np.full(n_long, long_m), np.full(n_short, short_m)])


def subchain_starts(sc: Scenario) -> list[int]:
    """Index of the first capsule of each sub-chain (``[0]`` for the serial chain)."""
    n = sc.twin.segments
    if RopeModel(sc.twin.rope_model) is RopeModel.CHAIN:
        return [0]
    return list(range(0, n, sc.twin.subchain_segments))


def _check(sc: Scenario) -> None:
    if sc.drone.rotor_count < 4 or sc.drone.rotor_count % 2:
        raise ConfigError(
            f"drone.rotor_count = {sc.drone.rotor_count}: the twin expected an even count >= 4"
        )
    tw = sc.twin
    if tw.rope_axial_stiffness_n > 0.0 and RopeModel(tw.rope_model) is not RopeModel.CHAIN:
        raise ConfigError(
            f"twin.rope_axial_stiffness_n = {tw.rope_axial_stiffness_n!r}: the axial "
            f"compliance expected twin.rope_model = chain (got {tw.rope_model})"
        )


def _solimp(sc: Scenario) -> list[float]:
    """Contact and junction impedance: d from 0.99 at contact to ``twin.contact_dmax`` at
    1 mm (docs/twin.md)."""
    dmax = sc.twin.contact_dmax
    return [min(0.99, dmax), dmax, 0.001, 0.5, 2.0]


def _options(spec: mujoco.MjSpec, sc: Scenario) -> None:
    import mujoco

    tw, o = sc.twin, spec.option
    o.timestep = tw.timestep_s
    o.gravity = [0.0, 0.0, -sc.world.gravity_mps2]
    o.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # implicit joint damping
    o.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # pyramidal cones hold less than exp(mu phi)
    o.impratio = tw.impratio
    o.solver = mujoco.mjtSolver.mjSOL_NEWTON
    o.iterations = tw.solver_iterations
    o.noslip_iterations = tw.noslip_iterations
    g = spec.default.geom
    g.solref = [tw.contact_timeconst_s, 1.0]
    g.solimp = _solimp(sc)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 960, 720


def _scenery(spec: mujoco.MjSpec, sc: Scenario) -> None:
    """Light, a floor (scenery only, 3 m below the branch, out of every contact), branch."""
    import mujoco

    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        width=256,
        height=256,
        rgb1=[0.25, 0.3, 0.35],
        rgb2=[0.3, 0.35, 0.4],
    )
    mat = spec.add_material(name="grid", texrepeat=[8, 8])
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    w = spec.worldbody
    w.add_light(pos=[0, -2, 4], dir=[0, 0.5, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    w.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        pos=[0, 0, -3],
        size=[5, 5, 0.1],
        material="grid",
        contype=0,
        conaffinity=0,
    )
    half = 0.5 * sc.twin.branch_length_m
    w.add_geom(
        name="branch",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        fromto=[-half, 0, 0, half, 0, 0],
        size=[sc.branch.radius_m, 0, 0],
        friction=[sc.tether.friction_coefficient, _TORSION, _ROLL],
        rgba=[0.45, 0.3, 0.15, 1],
    )


def _drone(spec: mujoco.MjSpec, sc: Scenario, free: bool, pos: np.ndarray):
    """The drone body: inertia, hub, drawn arms, rotor discs and sites, the tether point."""
    import mujoco

    d = sc.drone
    fric = [sc.tether.friction_coefficient, _TORSION, _ROLL]
    body = spec.worldbody.add_body(name="drone", pos=pos.tolist())
    if free:
        body.add_freejoint(name="drone")
    body.explicitinertial = True
    body.ipos, body.iquat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]  # unset ipos is NaN
    body.mass = d.mass_kg
    body.inertia = [d.inertia_xx_kg_m2, d.inertia_yy_kg_m2, d.inertia_zz_kg_m2]
    body.add_geom(
        name="hub",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[d.body_radius_m, 0, 0],
        mass=0.0,
        friction=fric,
        rgba=[0.2, 0.2, 0.25, 1],
    )
    for i, (x, y, z) in enumerate(rotor_positions(sc)):
        body.add_geom(  # arms are drawn only; hub and discs are the drone's collision shape
            name=f"arm{i}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            fromto=[0, 0, 0, x, y, 0],
            size=[_ARM_RADIUS_M, 0, 0],
            mass=0.0,
            contype=0,
            conaffinity=0,
            rgba=[0.3, 0.3, 0.3, 1],
        )
        body.add_geom(
            name=f"rotor{i}",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            pos=[x, y, z],
            size=[d.rotor_radius_m, _DISC_HALF_HEIGHT_M, 0],
            mass=0.0,
            friction=fric,
            rgba=[0.2, 0.5, 0.9, 0.35],
        )
        body.add_site(name=f"rotor{i}", pos=[x, y, z])
    body.add_site(name="attach", pos=[0, 0, -d.attach_offset_m])
    return body


def _capsule(parent, sc: Scenario, i: int, pos: list[float], joint: str):
    """Capsule ``i`` (local -z from its top end) under ``parent``, with ``joint``:
    ``"ball"``, ``"free"`` (a sub-chain's first capsule) or ``"none"``."""
    import mujoco

    t, tw = sc.tether, sc.twin
    seg = float(segment_lengths_m(sc)[i])
    body = parent.add_body(name=f"seg{i}", pos=pos)
    if joint == "free":
        # the armature of the free joint acts on all six dofs: 1e-5 kg of translation is
        # 4 % of a capsule, 1e-5 kg m^2 of rotation the same as on every ball joint
        body.add_joint(
            name=f"rope{i}", type=mujoco.mjtJoint.mjJNT_FREE, armature=tw.rope_armature_kg_m2
        )
    elif joint == "ball":
        if tw.rope_axial_stiffness_n > 0.0:
            # A slide joint before the ball joint moves the capsule along its parent's axis:
            # the link to the parent stretches by q. Stiffness EA / l; damping critical for
            # the capsule's axial mode (capsule mass plus the joint's armature).
            k_ax = tw.rope_axial_stiffness_n / seg
            m_ax = t.linear_density_kg_m * seg + tw.rope_axial_armature_kg
            body.add_joint(
                name=f"stretch{i}",
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=[0, 0, 1],
                stiffness=[k_ax, 0, 0],
                damping=[2.0 * math.sqrt(k_ax * m_ax), 0, 0],
                armature=tw.rope_axial_armature_kg,
            )
        # a rod's bending: M = EI kappa with kappa = angle / segment length
        body.add_joint(
            name=f"rope{i}",
            type=mujoco.mjtJoint.mjJNT_BALL,
            stiffness=[t.bending_stiffness_n_m2 / seg, 0, 0],
            damping=[t.bending_damping_n_m2_s / seg, 0, 0],
            armature=tw.rope_armature_kg_m2,
        )
    body.add_geom(
        name=f"seg{i}",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0, 0, 0, 0, 0, -seg],
        size=[t.radius_m, 0, 0],
        mass=t.linear_density_kg_m * seg,
        friction=[t.friction_coefficient, _TORSION, _ROLL],
        rgba=[0.9, 0.9, 0.9, 1],
    )
    return body


def _rope(spec: mujoco.MjSpec, sc: Scenario, drone, top: np.ndarray) -> None:
    """The capsules, hanging straight down from the tether point ``top`` (world), and the
    weight at the end; sub-chains after the first joined by connect equalities."""
    import mujoco

    t = sc.tether
    n = sc.twin.segments
    lengths = segment_lengths_m(sc)
    tops = np.concatenate([[0.0], np.cumsum(lengths)])  # arc length to each capsule's top
    starts = subchain_starts(sc)
    parent = None
    for i in range(n):
        if i == 0:
            parent = _capsule(drone, sc, 0, [0, 0, -sc.drone.attach_offset_m], "ball")
            # the tether point lies inside the hub: MuJoCo's parent-child filter keeps the
            # first capsule off it, but not when the drone is welded (part of the world)
            spec.add_exclude(bodyname1="drone", bodyname2="seg0")
        elif i in starts:
            pos = (top - np.array([0.0, 0.0, tops[i]])).tolist()
            parent = _capsule(spec.worldbody, sc, i, pos, "free")
            spec.add_equality(
                name=f"junction{i}",
                type=mujoco.mjtEq.mjEQ_CONNECT,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                name1=f"seg{i - 1}",
                name2=f"seg{i}",
                # the end of capsule i - 1, in its frame
                data=[0.0, 0.0, -lengths[i - 1]] + [0.0] * 7 + [1.0, 0.0],
                solref=[sc.twin.contact_timeconst_s, 1.0],
                solimp=_solimp(sc),
            )
            # the parent-child filter does not see across a junction
            spec.add_exclude(bodyname1=f"seg{i - 1}", bodyname2=f"seg{i}")
        else:
            parent = _capsule(parent, sc, i, [0.0, 0.0, -lengths[i - 1]], "ball")
    if parent is None:  # the loop ran at least once: segments >= 1 (config bounds)
        raise ValueError("the rope has no capsule")
    weight = parent.add_body(name="weight", pos=[0.0, 0.0, -lengths[-1]])
    weight.add_geom(
        name="weight",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[t.weight_radius_m, 0, 0],
        mass=t.weight_mass_kg,
        friction=[t.friction_coefficient, _TORSION, _ROLL],
        rgba=[0.8, 0.6, 0.1, 1],
    )


def _actuators(spec: mujoco.MjSpec, sc: Scenario) -> None:
    """One thrust actuator per rotor: force along the disc axis and its yaw reaction torque."""
    import mujoco

    km = sc.twin.rotor_torque_coefficient_m
    for i, s in enumerate(rotor_spin_signs(sc)):
        spec.add_actuator(
            name=f"rotor{i}",
            trntype=mujoco.mjtTrn.mjTRN_SITE,
            target=f"rotor{i}",
            gear=[0, 0, 1, 0, 0, s * km],
            ctrlrange=[0.0, sc.drone.max_thrust_per_rotor_n],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )


def _watch_sensors(spec: mujoco.MjSpec) -> None:
    """Two contact counters (``found``): the contacts of the drone's body and of the branch,
    counted in C each step; twin/sim.py reads them to look at contacts only when needed."""
    import mujoco

    for name, kind, obj in (
        ("drone_contacts", mujoco.mjtObj.mjOBJ_BODY, "drone"),
        ("branch_contacts", mujoco.mjtObj.mjOBJ_GEOM, "branch"),
    ):
        s = spec.add_sensor(
            name=name, type=mujoco.mjtSensor.mjSENS_CONTACT, objtype=kind, objname=obj
        )
        s.intprm[0] = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
        s.intprm[2] = 1  # one slot


def build_spec(
    sc: Scenario,
    *,
    drone_free: bool = True,
    drone_pos_m: tuple[float, float, float] | None = None,
    rope: bool = True,
) -> mujoco.MjSpec:
    """The twin's ``MjSpec`` (drone, rope, weight, branch) for ``sc``.

    Args:
        sc: the Scenario; reads drone, tether, branch, world and twin.
        drone_free: False welds the drone to the world (rope studies with a held end).
        drone_pos_m: drone start position; default: the flip start height, hanging rope
            clear of the branch, ``approach.start_distance_m`` before it (§V-C).
        rope: False leaves out rope and weight (the controller's tests fly the drone alone).

    Raises:
        ConfigError: fewer than 4 rotors (the attitude loop needs roll, pitch and yaw), or
            axial compliance on a rope model that has no slide joints.
    """
    import mujoco

    _check(sc)
    pos = (
        np.array([0.0, -sc.approach.start_distance_m, sc.tether.length_m])
        if drone_pos_m is None
        else np.asarray(drone_pos_m, dtype=float)
    )
    spec = mujoco.MjSpec()
    spec.modelname = "tetherperch"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.compiler.saveinertial = True  # the written MJCF carries every inertia it compiled
    _options(spec, sc)
    _scenery(spec, sc)
    drone = _drone(spec, sc, drone_free, pos)
    if rope:
        _rope(spec, sc, drone, pos - np.array([0.0, 0.0, sc.drone.attach_offset_m]))
    _actuators(spec, sc)
    _watch_sensors(spec)
    return spec


def _compiled(spec: mujoco.MjSpec, sc: Scenario) -> mujoco.MjModel:
    """``spec.compile()``, its refusal one line (a ConfigError naming the Scenario)."""
    try:
        return spec.compile()
    except ValueError as exc:  # MuJoCo's compiler: a massless rope, a body of no size
        from tetherperch.guards import scenario_changes

        raise ConfigError(
            f"twin: MuJoCo cannot build the model ({str(exc).splitlines()[0]}) with "
            f"{scenario_changes(sc)}; expected a Scenario with physical masses and sizes"
        ) from None


def mjcf(sc: Scenario, **kwargs) -> str:
    """The MJCF text of the twin (keyword arguments as :func:`build_spec`)."""
    spec = build_spec(sc, **kwargs)
    _compiled(spec, sc)
    return spec.to_xml()


def write_mjcf(sc: Scenario, path: str | Path, **kwargs) -> Path:
    """Write the twin's MJCF to ``path`` atomically (opens in MuJoCo's viewer: ``python -m
    mujoco.viewer --mjcf=PATH``); keyword arguments as :func:`build_spec`. Returns the path."""
    from tetherperch.io import write_text_atomic

    path = Path(path)
    write_text_atomic(path, mjcf(sc, **kwargs))
    return path


@dataclass(frozen=True)
class TwinModel:
    """A compiled twin with the ids the simulation reads; built by :func:`build_model`."""

    model: mujoco.MjModel
    rope_model: RopeModel
    drone_body: int  # body id of the drone
    weight_body: int  # body id of the weight (-1 without a rope)
    segment_bodies: np.ndarray  # (N,) body ids of the rope capsules, drone end first
    segment_geoms: np.ndarray  # (N,) geom ids of the capsules
    segment_joints: np.ndarray  # (N,) joint id of each capsule: ball, or free (sub-chain root)
    rotor_geoms: np.ndarray  # (n_rotors,) geom ids of the rotor discs
    hub_geom: int  # geom id of the drone's hub
    weight_geom: int  # geom id of the weight
    branch_geom: int  # geom id of the branch
    free_dof: int  # first dof of the drone's free joint, -1 when welded
    free_qpos: int  # first qpos of the free joint, -1 when welded
    segment_lengths_m: np.ndarray  # (N,) capsule lengths, drone end first

    @property
    def rope_dofs(self) -> np.ndarray:
        """(N,) first dof address of each capsule's joint."""
        return self.model.jnt_dofadr[self.segment_joints]


#: MuJoCo's warnings in this process, the last 32. Its own handler prints each to the
#: terminal (a second stderr line beside a command's one-line error) and appends it to
#: MUJOCO_LOG.TXT in the working folder (a file written on any run, failed or not); the twin
#: reads divergence from ``mjData.warning`` instead (``TwinSim.stable``).
MUJOCO_WARNINGS: collections.deque[str] = collections.deque(maxlen=32)


def keep_mujoco_warnings() -> None:
    """Route MuJoCo's warnings to :data:`MUJOCO_WARNINGS` (once per process; a handler the
    user installed stays)."""
    import mujoco

    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(MUJOCO_WARNINGS.append)


def build_model(sc: Scenario, **kwargs) -> TwinModel:
    """Compile the twin for ``sc`` (keyword arguments as :func:`build_spec`)."""
    import mujoco

    keep_mujoco_warnings()
    m = _compiled(build_spec(sc, **kwargs), sc)

    def find(kind, name: str) -> int:
        return int(mujoco.mj_name2id(m, kind, name))

    body, geom, joint = (
        mujoco.mjtObj.mjOBJ_BODY,
        mujoco.mjtObj.mjOBJ_GEOM,
        mujoco.mjtObj.mjOBJ_JOINT,
    )
    n = sc.twin.segments if kwargs.get("rope", True) else 0  # drone alone: no capsules
    free = find(joint, "drone")
    return TwinModel(
        model=m,
        rope_model=RopeModel(sc.twin.rope_model),
        drone_body=find(body, "drone"),
        weight_body=find(body, "weight"),
        segment_bodies=np.array([find(body, f"seg{i}") for i in range(n)], dtype=int),
        segment_geoms=np.array([find(geom, f"seg{i}") for i in range(n)], dtype=int),
        segment_joints=np.array([find(joint, f"rope{i}") for i in range(n)], dtype=int),
        rotor_geoms=np.array([find(geom, f"rotor{i}") for i in range(sc.drone.rotor_count)]),
        hub_geom=find(geom, "hub"),
        weight_geom=find(geom, "weight"),
        branch_geom=find(geom, "branch"),
        free_dof=int(m.jnt_dofadr[free]) if free >= 0 else -1,
        free_qpos=int(m.jnt_qposadr[free]) if free >= 0 else -1,
        segment_lengths_m=segment_lengths_m(sc) if n else np.zeros(0),
    )


# ---------------------------------------------------------------------------- posing


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _turn(have: np.ndarray, want: np.ndarray) -> np.ndarray:
    """The least rotation (quaternion) taking unit vector ``have`` to unit vector ``want``."""
    axis = np.cross(have, want)
    s, c = float(np.linalg.norm(axis)), float(np.clip(have @ want, -1.0, 1.0))
    if s < 1e-12:
        if c > 0.0:
            return np.array([1.0, 0.0, 0.0, 0.0])
        # opposite: half a turn about any axis normal to ``have``
        normal = np.cross(have, [1.0, 0.0, 0.0] if abs(have[0]) < 0.9 else [0.0, 1.0, 0.0])
        return np.concatenate([[0.0], normal / np.linalg.norm(normal)])
    angle = math.atan2(s, c)
    return np.concatenate([[math.cos(0.5 * angle)], math.sin(0.5 * angle) * axis / s])


def pose_rope(
    tm: TwinModel,
    data,
    nodes: np.ndarray,
    drone_quat: np.ndarray | None = None,
) -> None:
    """Lay the capsules on ``nodes`` (N + 1, 3), world frame, node 0 the tether point.

    Each capsule's frame is its parent's turned by the least rotation that points the
    capsule (local -z) along its chord, so the rope carries no twist. Ball joints get the
    relative quaternion, sub-chain roots their world position and orientation. The drone's
    own pose is the caller's (its orientation ``drone_quat``, default upright) and must put
    its tether point on node 0.
    """
    m = tm.model
    q_parent = np.array([1.0, 0.0, 0.0, 0.0]) if drone_quat is None else np.asarray(drone_quat)
    for i, j in enumerate(tm.segment_joints):
        chord = nodes[i + 1] - nodes[i]
        want = chord / np.linalg.norm(chord)
        have = quat_matrix(q_parent) @ np.array([0.0, 0.0, -1.0])
        turn = _turn(have, want)  # world frame
        q_world = _quat_mul(turn, q_parent)
        a = m.jnt_qposadr[j]
        if m.jnt_type[j] == 0:  # mjJNT_FREE
            data.qpos[a : a + 3] = nodes[i]
            data.qpos[a + 3 : a + 7] = q_world
        else:  # ball: relative to the parent, q_parent^-1 q_world
            conj = q_parent * np.array([1.0, -1.0, -1.0, -1.0])
            data.qpos[a : a + 4] = _quat_mul(conj, q_world)
        q_parent = q_world


def set_rope_velocity(tm: TwinModel, data, omega_w: np.ndarray, top_vel_w: np.ndarray) -> None:
    """Give capsule i the world angular velocity ``omega_w[i]`` (N, 3) and, where it is a
    sub-chain's root, its top end the world velocity ``top_vel_w[i]`` (N, 3).

    Needs the positions computed (``mj_kinematics`` or ``mj_forward`` after posing). Ball
    joints take the angular velocity relative to the parent in the child's frame; free
    joints their world linear velocity and body-frame angular velocity (MuJoCo's
    conventions). The drone's velocity is the caller's and is assumed zero.
    """
    m = tm.model
    prev = np.zeros(3)
    for i, j in enumerate(tm.segment_joints):
        rot = data.xmat[tm.segment_bodies[i]].reshape(3, 3)
        a = m.jnt_dofadr[j]
        if m.jnt_type[j] == 0:  # mjJNT_FREE
            data.qvel[a : a + 3] = top_vel_w[i]
            data.qvel[a + 3 : a + 6] = rot.T @ omega_w[i]
        else:
            data.qvel[a : a + 3] = rot.T @ (omega_w[i] - prev)
        prev = omega_w[i]
