"""The MuJoCo twin's model: drone, rope, sensor weight and branch, generated from a Scenario.

The MJCF is written from the :class:`~tetherperch.config.Scenario` alone (DESIGN.md: one
source for every constant): the drone (Table I) is a free body with its mass and inertia and
one thrust actuator per rotor; the tether (§IV) is a chain of ``twin.segments`` capsules
joined by ball joints, hanging from the tether point ``drone.attach_offset_m`` below the
centre of mass, with the sensor weight (a sphere centred on the rope's end) at its tip; the
branch (§V-A) is a fixed cylinder along the world x axis through the origin.

MuJoCo 4 dropped ``<composite type="cable">``, so the chain is spelled out; a 1D
``flexcomp`` is faster but its edges stretch and pass through the branch (docs/twin.md).

Contacts: every tether capsule collides with the branch, with the other capsules (MuJoCo
filters parent-child pairs, i.e. neighbours), with the weight and with the drone's hub and
rotor discs. Rotor discs and hub are what the mission reads as propeller and branch strikes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tetherperch.config import ConfigError, Scenario

if TYPE_CHECKING:  # mujoco is an optional extra; imported only where a model is built
    import mujoco

__all__ = ["TwinModel", "build_model", "mjcf", "rotor_positions", "write_mjcf"]

#: Capsule friction triple: sliding from the Scenario; torsional/rolling as MuJoCo's defaults.
_TORSION, _ROLL = 0.005, 0.0001


def _f(x: float) -> str:
    return f"{float(x):.9g}"


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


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


def _chain(sc: Scenario) -> str:
    """The rope: nested capsule bodies with ball joints, the weight body at the tip."""
    t, tw = sc.tether, sc.twin
    seg = t.length_m / tw.segments
    seg_mass = t.linear_density_kg_m * seg
    # Joint spring/damper of a rod: M = EI kappa, kappa = angle / segment length.
    k = t.bending_stiffness_n_m2 / seg
    c = t.bending_damping_n_m2_s / seg
    mu = t.friction_coefficient
    fric = _v(mu, _TORSION, _ROLL)
    weight = (
        f'<body name="weight" pos="0 0 {_f(-seg)}">'
        f'<geom name="weight" type="sphere" size="{_f(t.weight_radius_m)}" '
        f'mass="{_f(t.weight_mass_kg)}" friction="{fric}" rgba="0.8 0.6 0.1 1"/></body>'
    )
    stretch = ""
    if tw.rope_axial_stiffness_n > 0.0:
        # A slide joint before the ball joint moves the capsule along its parent's axis: the
        # link to the parent stretches by q. Stiffness EA / l; damping critical for the
        # capsule's axial mode (capsule mass plus the joint's armature).
        k_ax = tw.rope_axial_stiffness_n / seg
        c_ax = 2.0 * math.sqrt(k_ax * (seg_mass + tw.rope_axial_armature_kg))
        stretch = (
            f'type="slide" axis="0 0 1" stiffness="{_f(k_ax)}" damping="{_f(c_ax)}" '
            f'armature="{_f(tw.rope_axial_armature_kg)}"/>'
        )
    inner = weight
    for i in reversed(range(tw.segments)):
        pos = _v(0, 0, -sc.drone.attach_offset_m) if i == 0 else _v(0, 0, -seg)
        inner = (
            f'<body name="seg{i}" pos="{pos}">'
            + (f'<joint name="stretch{i}" {stretch}' if stretch else "")
            + f'<joint name="rope{i}" type="ball" stiffness="{_f(k)}" damping="{_f(c)}" '
            f'armature="{_f(tw.rope_armature_kg_m2)}"/>'
            f'<geom name="seg{i}" type="capsule" fromto="0 0 0 0 0 {_f(-seg)}" '
            f'size="{_f(t.radius_m)}" mass="{_f(seg_mass)}" friction="{fric}" '
            f'rgba="0.9 0.9 0.9 1"/>{inner}</body>'
        )
    return inner


def _drone(sc: Scenario, drone_free: bool, pos: np.ndarray, rope: bool = True) -> str:
    d, mu = sc.drone, sc.tether.friction_coefficient
    rotors = rotor_positions(sc)
    fric = _v(mu, _TORSION, _ROLL)
    parts = [
        f'<body name="drone" pos="{_v(*pos)}">',
        '<freejoint name="drone"/>' if drone_free else "",
        f'<inertial pos="0 0 0" mass="{_f(d.mass_kg)}" '
        f'diaginertia="{_v(d.inertia_xx_kg_m2, d.inertia_yy_kg_m2, d.inertia_zz_kg_m2)}"/>',
        f'<geom name="hub" type="sphere" size="{_f(d.body_radius_m)}" mass="0" '
        f'friction="{fric}" rgba="0.2 0.2 0.25 1"/>',
    ]
    for i, (x, y, z) in enumerate(rotors):
        # Arms are drawn only; hub and discs are the drone's collision shape.
        parts.append(
            f'<geom name="arm{i}" type="capsule" fromto="0 0 0 {_v(x, y, 0)}" size="0.008" '
            f'mass="0" contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>'
        )
        parts.append(
            f'<geom name="rotor{i}" type="cylinder" pos="{_v(x, y, z)}" '
            f'size="{_f(d.rotor_radius_m)} 0.004" mass="0" friction="{fric}" '
            f'rgba="0.2 0.5 0.9 0.35"/>'
        )
        parts.append(f'<site name="rotor{i}" pos="{_v(x, y, z)}"/>')
    parts.append(f'<site name="attach" pos="{_v(0, 0, -d.attach_offset_m)}"/>')
    if rope:
        parts.append(_chain(sc))
    parts.append("</body>")
    return "".join(parts)


def _actuators(sc: Scenario) -> str:
    """One thrust actuator per rotor: force along the disc axis and its yaw reaction torque."""
    km = sc.twin.rotor_torque_coefficient_m
    tmax = sc.drone.max_thrust_per_rotor_n
    rows = [
        f'<general name="rotor{i}" site="rotor{i}" gear="0 0 1 0 0 {_f(s * km)}" '
        f'ctrlrange="0 {_f(tmax)}"/>'
        for i, s in enumerate(rotor_spin_signs(sc))
    ]
    return "<actuator>" + "".join(rows) + "</actuator>"


def mjcf(
    sc: Scenario,
    *,
    drone_free: bool = True,
    drone_pos_m: tuple[float, float, float] | None = None,
    rope: bool = True,
) -> str:
    """The MJCF text of the twin (drone, rope, weight, branch) for ``sc``.

    Args:
        sc: the Scenario; reads drone, tether, branch, world and twin.
        drone_free: False welds the drone to the world (rope studies with a held end).
        drone_pos_m: drone start position; default: the flip start height, hanging rope
            clear of the branch, ``approach.start_distance_m`` before it (§V-C).
        rope: False leaves out rope and weight (the controller's tests fly the drone alone).

    Returns:
        The MJCF document as a string.

    Raises:
        ConfigError: fewer than 4 rotors (the attitude loop needs roll, pitch and yaw).
    """
    if sc.drone.rotor_count < 4 or sc.drone.rotor_count % 2:
        raise ConfigError(
            f"drone.rotor_count = {sc.drone.rotor_count}: the twin expected an even count >= 4"
        )
    tw, g = sc.twin, sc.world.gravity_mps2
    pos = (
        np.array([0.0, -sc.approach.start_distance_m, sc.tether.length_m])
        if drone_pos_m is None
        else np.asarray(drone_pos_m, dtype=float)
    )
    half = 0.5 * tw.branch_length_m
    mu = sc.tether.friction_coefficient
    return (
        '<mujoco model="tetherperch">'
        '<compiler angle="radian" autolimits="true"/>'
        f'<option timestep="{_f(tw.timestep_s)}" gravity="0 0 {_f(-g)}" integrator="implicitfast" '
        f'cone="elliptic" impratio="{_f(tw.impratio)}" solver="Newton" '
        f'iterations="{tw.solver_iterations}" noslip_iterations="{tw.noslip_iterations}"/>'
        '<visual><global offwidth="960" offheight="720"/></visual>'
        f'<default><geom solref="{_f(tw.contact_timeconst_s)} 1" '
        f'solimp="{_f(min(0.99, tw.contact_dmax))} {_f(tw.contact_dmax)} 0.001 0.5 2"/></default>'
        "<asset>"
        '<texture name="grid" type="2d" builtin="checker" width="256" height="256" '
        'rgb1="0.25 0.3 0.35" rgb2="0.3 0.35 0.4"/>'
        '<material name="grid" texture="grid" texrepeat="8 8"/>'
        "</asset>"
        "<worldbody>"
        '<light pos="0 -2 4" dir="0 0.5 -1" directional="true"/>'
        # The floor is scenery only: 3 m below the branch, out of every contact.
        '<geom name="floor" type="plane" pos="0 0 -3" size="5 5 0.1" material="grid" '
        'contype="0" conaffinity="0"/>'
        f'<geom name="branch" type="cylinder" fromto="{_v(-half, 0, 0, half, 0, 0)}" '
        f'size="{_f(sc.branch.radius_m)}" friction="{_v(mu, _TORSION, _ROLL)}" '
        'rgba="0.45 0.3 0.15 1"/>'
        f"{_drone(sc, drone_free, pos, rope)}"
        "</worldbody>"
        f"{_actuators(sc)}"
        "</mujoco>"
    )


def write_mjcf(sc: Scenario, path: str | Path, **kwargs) -> Path:
    """Write the twin's MJCF to ``path`` (opens in MuJoCo's viewer: ``python -m mujoco.viewer
    --mjcf=PATH``); keyword arguments as :func:`mjcf`. Returns the path."""
    path = Path(path)
    path.write_text(mjcf(sc, **kwargs), encoding="utf-8")
    return path


@dataclass(frozen=True)
class TwinModel:
    """A compiled twin with the ids the simulation reads; built by :func:`build_model`."""

    model: mujoco.MjModel
    drone_body: int  # body id of the drone
    weight_body: int  # body id of the weight
    segment_bodies: np.ndarray  # (N,) body ids of the rope capsules, drone end first
    segment_geoms: np.ndarray  # (N,) geom ids of the capsules
    rotor_geoms: np.ndarray  # (n_rotors,) geom ids of the rotor discs
    hub_geom: int  # geom id of the drone's hub
    weight_geom: int  # geom id of the weight
    branch_geom: int  # geom id of the branch
    rope_dofs: np.ndarray  # (3 N,) dof addresses of the ball joints
    rope_qpos: np.ndarray  # (N,) qpos addresses of the ball joints (4 each)
    free_dof: int  # first dof of the drone's free joint, -1 when welded
    free_qpos: int  # first qpos of the free joint, -1 when welded
    segment_length_m: float  # L / N


def build_model(sc: Scenario, **kwargs) -> TwinModel:
    """Compile the twin for ``sc`` (keyword arguments as :func:`mjcf`)."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(mjcf(sc, **kwargs))
    n = sc.twin.segments

    def body(name: str) -> int:
        return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name))

    def geom(name: str) -> int:
        return int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name))

    if not kwargs.get("rope", True):
        n = 0  # drone alone: no capsules, weight ids are -1
    joints = [int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"rope{i}")) for i in range(n)]
    free = int(mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "drone"))
    rope_dofs = np.array([m.jnt_dofadr[j] + k for j in joints for k in range(3)], dtype=int)
    return TwinModel(
        model=m,
        drone_body=body("drone"),
        weight_body=body("weight"),
        segment_bodies=np.array([body(f"seg{i}") for i in range(n)], dtype=int),
        segment_geoms=np.array([geom(f"seg{i}") for i in range(n)], dtype=int),
        rotor_geoms=np.array([geom(f"rotor{i}") for i in range(sc.drone.rotor_count)]),
        hub_geom=geom("hub"),
        weight_geom=geom("weight"),
        branch_geom=geom("branch"),
        rope_dofs=rope_dofs,
        rope_qpos=np.array([m.jnt_qposadr[j] for j in joints], dtype=int),
        free_dof=int(m.jnt_dofadr[free]) if free >= 0 else -1,
        free_qpos=int(m.jnt_qposadr[free]) if free >= 0 else -1,
        segment_length_m=sc.tether.length_m / sc.twin.segments,
    )
