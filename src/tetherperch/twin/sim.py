"""One running twin: the MuJoCo data, stepped, read and watched (the mission's phases use it).

:class:`TwinSim` owns one ``MjData`` of a :class:`~tetherperch.twin.model.TwinModel`. It
steps the physics (``mj_step`` with ``nstep`` in C), reads the drone's state on plain
floats for the 500 Hz control loop, and classifies contacts: two of MuJoCo's contact
sensors count, each step, the contacts of the drone's body and of the branch, so the Python
side looks at ``mjData.contact`` only when something touched the drone (a strike) or while
it waits for the rope's first touch of the branch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tetherperch.config import Scenario
from tetherperch.twin import rope
from tetherperch.twin.model import TwinModel, pose_rope

__all__ = [
    "BRANCH",
    "CAPSULE",
    "HUB",
    "OTHER",
    "ROTOR",
    "WEIGHT",
    "Contacts",
    "TwinSim",
    "geom_kinds",
]

#: The kinds of the twin's geoms (:func:`geom_kinds`).
OTHER, BRANCH, ROTOR, HUB, CAPSULE, WEIGHT = range(6)


def geom_kinds(tm: TwinModel) -> np.ndarray:
    """(ngeom,) int8 the kind of each geom of the twin ``tm`` (a ``TwinModel``): one of
    OTHER, BRANCH, ROTOR, HUB, CAPSULE, WEIGHT."""
    cls = np.full(tm.model.ngeom, OTHER, dtype=np.int8)
    cls[tm.branch_geom] = BRANCH
    cls[tm.rotor_geoms] = ROTOR
    cls[tm.hub_geom] = HUB
    cls[tm.segment_geoms] = CAPSULE
    if tm.weight_geom >= 0:
        cls[tm.weight_geom] = WEIGHT
    return cls


@dataclass(frozen=True)
class Contacts:
    """What touches what now (contacts with negative distance)."""

    rope_on_branch: bool  # a capsule or the weight on the branch
    drone_on_branch: bool  # the hub or a rotor disc on the branch (a branch strike)
    rotor_on_rope: bool  # a rotor disc on a capsule or the weight (a propeller strike)
    capsule_pairs: np.ndarray  # (K, 2) indices of capsules touching each other
    weight_on: np.ndarray  # (J,) indices of capsules touching the weight


class TwinSim:
    """A twin in motion: ``sim = TwinSim(sc, tm)``, ``sim.step(k)``, ``sim.contacts()``."""

    def __init__(self, sc: Scenario, tm: TwinModel) -> None:
        import mujoco

        self.sc, self.tm, self.m = sc, tm, tm.model
        self.d = mujoco.MjData(tm.model)
        self._step = mujoco.mj_step
        self._bad = int(mujoco.mjtWarning.mjWARN_BADQACC)
        m = self.m
        self._cls = geom_kinds(tm)
        seg_index = np.full(m.ngeom, -1, dtype=np.int32)
        seg_index[tm.segment_geoms] = np.arange(len(tm.segment_geoms))
        self._seg = seg_index
        sensor = mujoco.mjtObj.mjOBJ_SENSOR
        ids = [mujoco.mj_name2id(m, sensor, n) for n in ("drone_contacts", "branch_contacts")]
        self._watch = [int(m.sensor_adr[i]) if i >= 0 else -1 for i in ids]
        self.rc_m = sc.branch.radius_m + sc.tether.radius_m
        self.set_timestep(sc.twin.timestep_s)  # a reused model may carry another
        self.set_speculative(False)
        self.set_solver("newton")
        q, v = tm.free_qpos, tm.free_dof
        self._q, self._v = (q, q + 7), (v, v + 6)

    # ------------------------------------------------------------------ state

    @property
    def time_s(self) -> float:
        return float(self.d.time)

    @property
    def timestep_s(self) -> float:
        return self._dt

    def set_timestep(self, dt_s: float) -> None:
        """Step by ``dt_s`` from now on. The contacts' and junctions' time constant keeps its
        ratio to the step (``twin.contact_timeconst_s`` at ``twin.timestep_s``: two steps):
        a rope pressed into the branch sinks about its speed times that constant."""
        tw = self.sc.twin
        self.m.opt.timestep = dt_s
        self._dt = float(dt_s)
        tc = tw.contact_timeconst_s * dt_s / tw.timestep_s
        self.m.geom_solref[:, 0] = tc
        self.m.eq_solref[:, 0] = tc

    def set_solver(self, name: str) -> None:
        """MuJoCo's constraint solver from now on: ``"newton"`` or ``"pgs"``."""
        import mujoco

        self.m.opt.solver = {
            "newton": mujoco.mjtSolver.mjSOL_NEWTON,
            "pgs": mujoco.mjtSolver.mjSOL_PGS,
        }[name]

    def set_speculative(self, on: bool) -> None:
        """MuJoCo's speculative contacts (4.0): contacts a fast capsule would make within the
        step are added before it, so that it lands on the surface instead of inside it."""
        import mujoco

        bit = int(mujoco.mjtEnableBit.mjENBL_SPECULATIVE)
        flags = int(self.m.opt.enableflags)
        self.m.opt.enableflags = flags | bit if on else flags & ~bit

    def rope_reach_m(self) -> float:
        """The rope's nearest approach to the branch's surface now [m] (capsule tops)."""
        yz = self.d.xpos[self.tm.segment_bodies, 1:]
        return math.sqrt(float(np.min(np.einsum("ij,ij->i", yz, yz)))) - self.rc_m

    def place(self, drone_pos_m: np.ndarray, nodes: np.ndarray | None = None) -> None:
        """Put the drone upright at rest at ``drone_pos_m`` and the rope on ``nodes``
        (N + 1, 3; default: hanging straight down from the tether point)."""
        import mujoco

        q = self.tm.free_qpos
        self.d.qpos[q : q + 3] = drone_pos_m
        self.d.qpos[q + 3 : q + 7] = [1.0, 0.0, 0.0, 0.0]
        if len(self.tm.segment_bodies):
            if nodes is None:
                top = np.asarray(drone_pos_m) - [0.0, 0.0, self.sc.drone.attach_offset_m]
                down = np.concatenate([[0.0], np.cumsum(self.tm.segment_lengths_m)])
                nodes = top - down[:, None] * np.array([0.0, 0.0, 1.0])
            pose_rope(self.tm, self.d, nodes)
        self.d.qvel[:] = 0.0
        mujoco.mj_forward(self.m, self.d)

    def drone(self) -> tuple[list[float], list[float], tuple[float, ...], list[float]]:
        """(position, world velocity, rotation row-major 9, body angular velocity), floats."""
        q = self.d.qpos[self._q[0] : self._q[1]].tolist()
        v = self.d.qvel[self._v[0] : self._v[1]].tolist()
        w, x, y, z = q[3:]
        rot = (
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
        )  # fmt: skip
        return q[:3], v[:3], rot, v[3:]

    def set_thrusts(self, thrusts_n) -> None:
        self.d.ctrl[:] = thrusts_n

    def push_drone(self, force_n) -> None:
        """An external force on the drone's centre of mass (a gust), world frame."""
        self.d.xfrc_applied[self.tm.drone_body, :3] = force_n

    def step(self, n: int = 1) -> bool:
        """Advance ``n`` physics steps; False when MuJoCo found a bad acceleration (a
        numerical failure: the run is ``unstable``, never a perch)."""
        self._step(self.m, self.d, n)
        return self.d.warning[self._bad].number == 0

    # ------------------------------------------------------------------ rope

    def rope_ends(self) -> np.ndarray:
        """(N + 1, 3) the capsules' end points: tether point, joints, the weight's centre.
        Body frames sit at each capsule's top end; positions are MuJoCo's of the last step."""
        d, tm = self.d, self.tm
        return np.vstack([d.xpos[tm.segment_bodies], d.xpos[tm.weight_body][None]])

    def weight_pos(self) -> np.ndarray:
        return self.d.xpos[self.tm.weight_body].copy()

    def penetration_m(self) -> float:
        """Deepest capsule centre inside the branch [m] (<= 0: none)."""
        return rope.penetration_m(
            self.d.xipos[self.tm.segment_bodies],
            self.sc.branch.radius_m,
            self.sc.twin.branch_length_m,
        )

    def junction_gap_m(self) -> float:
        """Widest opening of the sub-chains' junctions now [m] (0 for the serial chain): the
        connect equalities are soft constraints."""
        m, d = self.m, self.d
        if m.neq == 0:
            return 0.0
        b1, b2 = m.eq_obj1id, m.eq_obj2id
        rot = d.xmat[b1].reshape(-1, 3, 3)
        end1 = d.xpos[b1] + np.einsum("kij,kj->ki", rot, m.eq_data[:, :3])
        return float(np.linalg.norm(end1 - d.xpos[b2], axis=1).max())

    def wound_turns(self) -> float:
        return rope.wound_turns(self.rope_ends(), self.rc_m)

    def drone_side_m(self) -> float:
        return rope.drone_side_m(self.rope_ends(), self.rc_m, self.tm.segment_lengths_m)

    # ------------------------------------------------------------------ contacts

    def touch_counts(self) -> tuple[float, float]:
        """(contacts of the drone's body, contacts of the branch) found this step."""
        sd = self.d.sensordata
        a, b = self._watch
        return (float(sd[a]) if a >= 0 else math.inf, float(sd[b]) if b >= 0 else math.inf)

    def contacts(self) -> Contacts:
        """Classify the current contacts (only those with negative distance)."""
        d = self.d
        n = d.ncon
        empty = np.zeros((0, 2), dtype=np.int32)
        if n == 0:
            return Contacts(False, False, False, empty, np.zeros(0, dtype=np.int32))
        c = d.contact
        geom = c.geom[:n]
        keep = c.dist[:n] < 0.0
        geom = geom[keep]
        cls = self._cls[geom]
        a, b = cls[:, 0], cls[:, 1]

        def pair(x: int, ys: tuple[int, ...]) -> np.ndarray:
            ya = np.isin(b, ys)
            yb = np.isin(a, ys)
            return ((a == x) & ya) | ((b == x) & yb)

        rope_kinds = (CAPSULE, WEIGHT)
        caps = (a == CAPSULE) & (b == CAPSULE)
        w_a, w_b = (a == WEIGHT) & (b == CAPSULE), (b == WEIGHT) & (a == CAPSULE)
        weight_on = np.concatenate([self._seg[geom[w_a, 1]], self._seg[geom[w_b, 0]]])
        return Contacts(
            rope_on_branch=bool(pair(BRANCH, rope_kinds).any()),
            drone_on_branch=bool(pair(BRANCH, (ROTOR, HUB)).any()),
            rotor_on_rope=bool(pair(ROTOR, rope_kinds).any()),
            capsule_pairs=self._seg[geom[caps]],
            weight_on=weight_on,
        )
