"""A :class:`~tetherperch.record.recording.Recording` as ROS 2 messages, topic by topic.

The topics, in :data:`TOPICS` (docs/recording.md has them with their units):

- ``/tf``: map -> base_link, base_link -> tether_point, map -> weight, every sample;
- ``/drone/pose``, ``/drone/twist``: in ``map``, every sample;
- ``/drone/thrust``: the rotors' thrusts (or the collective) [N], every sample;
- ``/rope``: the rope and the weight as markers, every sample of a source with a rope;
- ``/branch``: a cylinder marker, at the first sample of each second;
- ``/contacts``: the penetrating contacts as point markers, every sample of the twin;
- ``/mission/phase``: at the first sample and at each change; ``/mission/outcome``: once,
  at the last sample.

Messages are plain dicts of the ``.msg`` fields (record/ros2_msgs.py); the writer encodes
them to CDR. Stamps are the run's own clock from 0 (simulated time, not wall time).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from tetherperch.record.recording import CONTACT_KINDS, Recording

__all__ = [
    "BASE_FRAME",
    "TETHER_FRAME",
    "TOPICS",
    "WEIGHT_FRAME",
    "WORLD_FRAME",
    "Message",
    "messages",
    "stamp",
]

#: REP-105's world-fixed frame: RViz's default fixed frame, the root of the TF tree.
WORLD_FRAME = "map"
BASE_FRAME = "base_link"  # the drone's body (FLU) at its CoM
TETHER_FRAME = "tether_point"  # on base_link, ``tether_offset_m`` below the CoM
WEIGHT_FRAME = "weight"  # the weight's centre, axes along map's

#: topic -> ROS 2 type.
TOPICS: dict[str, str] = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/drone/pose": "geometry_msgs/msg/PoseStamped",
    "/drone/twist": "geometry_msgs/msg/TwistStamped",
    "/drone/thrust": "std_msgs/msg/Float64MultiArray",
    "/rope": "visualization_msgs/msg/MarkerArray",
    "/branch": "visualization_msgs/msg/Marker",
    "/contacts": "visualization_msgs/msg/MarkerArray",
    "/mission/phase": "std_msgs/msg/String",
    "/mission/outcome": "std_msgs/msg/String",
}

# visualization_msgs/Marker's constants
_SPHERE, _CYLINDER, _LINE_STRIP, _SPHERE_LIST = 2, 3, 4, 7
_ADD, _DELETE = 0, 2
#: Drawn widths [m]: the 3 mm tether would be a hairline; contact points as small dots.
ROPE_LINE_WIDTH_M = 0.01
CONTACT_DOT_M = 0.012
_COLORS = {
    "rope": (1.0, 0.55, 0.0, 1.0),
    "weight": (0.85, 0.1, 0.1, 1.0),
    "branch": (0.45, 0.3, 0.15, 1.0),
    "rope_on_branch": (0.1, 0.8, 0.2, 1.0),
    "drone_on_branch": (1.0, 0.0, 0.0, 1.0),
    "rotor_on_rope": (1.0, 0.0, 1.0, 1.0),
    "rope_on_rope": (1.0, 0.85, 0.0, 1.0),
    "other": (0.6, 0.6, 0.6, 1.0),
}


@dataclass(frozen=True)
class Message:
    """One message to write: its topic, its time [ns] and its fields."""

    topic: str
    log_time_ns: int
    data: dict[str, Any]


def stamp(t_ns: int) -> dict[str, int]:
    """builtin_interfaces/Time of a time in ns."""
    return {"sec": t_ns // 1_000_000_000, "nanosec": t_ns % 1_000_000_000}


def _header(t_ns: int, frame: str) -> dict[str, Any]:
    return {"stamp": stamp(t_ns), "frame_id": frame}


def _xyz(v) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _quat(q_wxyz) -> dict[str, float]:
    w, x, y, z = (float(v) for v in q_wxyz)
    return {"x": x, "y": y, "z": z, "w": w}


def _color(name: str) -> dict[str, float]:
    return dict(zip("rgba", _COLORS[name], strict=True))


_IDENTITY = (1.0, 0.0, 0.0, 0.0)


def _transform(t_ns: int, parent: str, child: str, xyz, q_wxyz=_IDENTITY) -> dict[str, Any]:
    return {
        "header": _header(t_ns, parent),
        "child_frame_id": child,
        "transform": {"translation": _xyz(xyz), "rotation": _quat(q_wxyz)},
    }


def _marker(t_ns: int, ns: str, kind: int, **fields: Any) -> dict[str, Any]:
    """A Marker in ``map`` (id 0 of its namespace), drawn until replaced."""
    return {
        "header": _header(t_ns, WORLD_FRAME),
        "ns": ns,
        "id": 0,
        "type": kind,
        "action": _ADD,
        "pose": {"position": _xyz((0.0, 0.0, 0.0)), "orientation": _quat(_IDENTITY)},
        "color": _color(ns if ns in _COLORS else "other"),
        **fields,
    }


def tf_message(rec: Recording, k: int, t_ns: int) -> dict[str, Any]:
    """The TF tree at sample ``k``: map -> base_link -> tether_point, and map -> weight."""
    tfs = [
        _transform(t_ns, WORLD_FRAME, BASE_FRAME, rec.pos_m[k], rec.quat_wxyz[k]),
        _transform(t_ns, BASE_FRAME, TETHER_FRAME, (0.0, 0.0, -rec.tether_offset_m)),
    ]
    if np.all(np.isfinite(rec.weight_m[k])):
        tfs.append(_transform(t_ns, WORLD_FRAME, WEIGHT_FRAME, rec.weight_m[k]))
    return {"transforms": tfs}


def pose_message(rec: Recording, k: int, t_ns: int) -> dict[str, Any]:
    pose = {"position": _xyz(rec.pos_m[k]), "orientation": _quat(rec.quat_wxyz[k])}
    return {"header": _header(t_ns, WORLD_FRAME), "pose": pose}


def twist_message(rec: Recording, k: int, t_ns: int) -> dict[str, Any]:
    """Both the CoM velocity and the angular velocity in ``map``'s axes."""
    twist = {"linear": _xyz(rec.vel_mps[k]), "angular": _xyz(rec.omega_rad_s[k])}
    return {"header": _header(t_ns, WORLD_FRAME), "twist": twist}


def thrust_message(rec: Recording, k: int) -> dict[str, Any]:
    """The thrusts [N], one dimension labelled by what they are ("rotor", "collective")."""
    n = len(rec.thrust_labels)
    label = "collective" if rec.thrust_labels == ("collective",) else "rotor"
    layout = {"dim": [{"label": label, "size": n, "stride": n}], "data_offset": 0}
    return {"layout": layout, "data": [float(x) for x in rec.thrust_n[k]]}


def rope_message(rec: Recording, k: int, t_ns: int) -> dict[str, Any]:
    """The rope as a line from the tether point, and the weight as a sphere."""
    markers = [
        _marker(
            t_ns,
            "rope",
            _LINE_STRIP,
            scale=_xyz((ROPE_LINE_WIDTH_M, 0.0, 0.0)),
            points=[_xyz(p) for p in rec.rope_m[k]],
        )
    ]
    if np.all(np.isfinite(rec.weight_m[k])):
        d = 2.0 * rec.weight_radius_m
        pose = {"position": _xyz(rec.weight_m[k]), "orientation": _quat(_IDENTITY)}
        markers.append(_marker(t_ns, "weight", _SPHERE, pose=pose, scale=_xyz((d, d, d))))
    return {"markers": markers}


def branch_message(rec: Recording, t_ns: int) -> dict[str, Any]:
    """The branch: a cylinder on the x axis (a Marker's cylinder stands on z: turned about y)."""
    d = 2.0 * rec.branch_radius_m
    s = math.sqrt(0.5)
    pose = {"position": _xyz((0.0, 0.0, 0.0)), "orientation": _quat((s, 0.0, s, 0.0))}
    return _marker(t_ns, "branch", _CYLINDER, pose=pose, scale=_xyz((d, d, rec.branch_length_m)))


def contacts_message(rows: np.ndarray, t_ns: int) -> dict[str, Any]:
    """The penetrating contacts of one sample (``rows`` of :attr:`Recording.contacts`), one
    sphere list per kind; a kind with none is deleted, so the last sample's dots go."""
    markers = []
    for i, kind in enumerate(CONTACT_KINDS):
        pts = rows[rows[:, 4] == i, 1:4]
        m = _marker(
            t_ns,
            kind,
            _SPHERE_LIST,
            scale=_xyz((CONTACT_DOT_M,) * 3),
            points=[_xyz(p) for p in pts],
        )
        if not len(pts):
            m["action"] = _DELETE
        markers.append(m)
    return {"markers": markers}


def messages(rec: Recording) -> Iterator[Message]:
    """Every message of ``rec`` in time order (per sample: the topics of :data:`TOPICS`)."""
    times = np.rint(rec.t_s * 1e9).astype(np.int64)
    second = np.floor(rec.t_s).astype(np.int64)
    has_rope = rec.rope_m.shape[1] > 0
    contacts = rec.contacts
    if contacts is not None:
        split = np.searchsorted(contacts[:, 0], np.arange(rec.samples + 1), side="left")
    last_phase = None
    for k in range(rec.samples):
        t = int(times[k])
        yield Message("/tf", t, tf_message(rec, k, t))
        yield Message("/drone/pose", t, pose_message(rec, k, t))
        yield Message("/drone/twist", t, twist_message(rec, k, t))
        yield Message("/drone/thrust", t, thrust_message(rec, k))
        if has_rope:
            yield Message("/rope", t, rope_message(rec, k, t))
        if k == 0 or second[k] != second[k - 1]:  # it stands still: once a second, for seeks
            yield Message("/branch", t, branch_message(rec, t))
        if contacts is not None:
            rows = contacts[split[k] : split[k + 1]]
            yield Message("/contacts", t, contacts_message(rows, t))
        if rec.phase[k] != last_phase:
            last_phase = rec.phase[k]
            yield Message("/mission/phase", t, {"data": last_phase})
    if rec.samples:
        yield Message("/mission/outcome", int(times[-1]), {"data": rec.outcome})
