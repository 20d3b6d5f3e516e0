"""Measures of the twin's rope on the branch: pure functions of capsule end points.

The rope is N capsules; ``ends`` (N + 1, 3) are their end points in the world frame, drone
end first: the tether point, the joints between capsules, the weight's centre. The branch
is the x axis; ``rc`` is the branch radius plus the rope radius (the centre line of a rope
lying on it). A capsule is *on the branch* when its middle (its point nearest the axis)
lies within ``tol_m`` of that centre line.

Also here: the wrapped start of the perch phases (:func:`wrapped_rope_nodes`), the rope as
the wrap phase leaves it (§III-A).
"""

from __future__ import annotations

import math

import numpy as np

from tetherperch.config import Scenario

__all__ = [
    "NEAR_BRANCH_M",
    "ON_BRANCH_M",
    "TOUCH_M",
    "drone_side_m",
    "longest_run",
    "middles",
    "on_branch",
    "penetration_m",
    "polar_turns",
    "spare_wrap_m",
    "wound_turns",
    "wrapped_rope_nodes",
]

# How close to the rope's centre line on the branch (``rc_m``) a capsule's middle lies, in the
# three senses the twin uses (``on_branch(ends, rc_m, tol_m)`` with each):
#: lying on the branch: the wound run the slip test watches and the wrap measures;
ON_BRANCH_M = 0.004
#: touching it: where the drone's side of the rope first meets the branch (the flip start);
TOUCH_M = 0.0015
#: near it: the wound run and the rope just lifting off it, which the strike test counts as
#: neither side when it tells the tether's drone side from its weight side.
NEAR_BRANCH_M = 0.05

#: Rope centre line this far outside the branch's surface when the wrapped start is built:
#: dropped 1 mm onto the branch, the light short capsules sank their centres 0.06 mm inside.
_CLEARANCE_M = 0.0002


def middles(ends: np.ndarray) -> np.ndarray:
    """Capsule middles (N, 3) of the end points (N + 1, 3)."""
    return 0.5 * (ends[1:] + ends[:-1])


def on_branch(ends: np.ndarray, rc_m: float, tol_m: float = ON_BRANCH_M) -> np.ndarray:
    """(N,) bool: the capsule's middle lies within ``tol_m`` of the centre line ``rc_m``."""
    mid = middles(ends)
    return np.hypot(mid[:, 1], mid[:, 2]) <= rc_m + tol_m


def longest_run(flags: np.ndarray) -> tuple[int, int]:
    """(start, stop) of the longest run of True in ``flags`` (stop exclusive; (0, 0) if none)."""
    padded = np.concatenate([[False], np.asarray(flags, bool), [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    if edges.size == 0:
        return 0, 0
    starts, stops = edges[0::2], edges[1::2]
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k])


def polar_turns(yz: np.ndarray) -> float:
    """Unwrapped polar angle travelled along the points (K, 2) round the axis / 2 pi."""
    if len(yz) < 2:
        return 0.0
    a = np.unwrap(np.arctan2(yz[:, 1], yz[:, 0]))
    return float(abs(a[-1] - a[0]) / (2.0 * math.pi))


def wound_turns(ends: np.ndarray, rc_m: float, tol_m: float = ON_BRANCH_M) -> float:
    """Turns of rope lying on the branch: the longest run of capsules on it, the polar angle
    its end points span / 2 pi (chord ends included)."""
    i, j = longest_run(on_branch(ends, rc_m, tol_m))
    return polar_turns(ends[i : j + 1, 1:]) if j > i else 0.0


def drone_side_m(
    ends: np.ndarray, rc_m: float, lengths_m: np.ndarray, tol_m: float = ON_BRANCH_M
) -> float:
    """Rope from the tether point to the middle of the first capsule on the branch [m] (the
    whole tether when none is); ``lengths_m`` (N,) the capsules' lengths."""
    on = np.flatnonzero(on_branch(ends, rc_m, tol_m))
    if not on.size:
        return float(np.sum(lengths_m))
    i = int(on[0])
    return float(np.sum(lengths_m[:i]) + 0.5 * lengths_m[i])


def penetration_m(centres: np.ndarray, branch_radius_m: float, branch_length_m: float) -> float:
    """How deep the deepest capsule centre (K, 3) lies inside the branch [m] (<= 0: none)."""
    dist = np.hypot(centres[:, 1], centres[:, 2])
    inside_x = np.abs(centres[:, 0]) <= 0.5 * branch_length_m
    return float(np.max(np.where(inside_x, branch_radius_m - dist, -np.inf)))


def wrapped_rope_nodes(sc: Scenario) -> tuple[np.ndarray, float]:
    """Node positions of the rope wrapped on the branch, (N + 1, 3), and the wrap angle.

    Node 0 is the tether point of a drone upright at the flip start; node N the weight's
    centre. The drone's side runs level to the bottom of the branch in whole capsules
    (the ones that reach nearest to L_free). The wound part is a helix of radius
    R = sqrt((r_c + c)^2 + (l_max / 2)^2) (r_c: branch plus rope radius, c a 0.2 mm clearance,
    l_max its longest capsule), so that each straight capsule's middle, the point nearest
    the axis, lies at least c outside the branch. The helix turns from the bottom of the
    branch counter-clockwise as far as the rope goes while its end stays in the lower
    quarter on the -y side (polar angle pi to 3 pi / 2 in its last turn), so that the
    capsules left over and the weight hang straight down clear of the branch: at least
    3 pi / 2, as much rope wound as the flip start leaves. Its pitch keeps neighbouring turns
    two rope diameters apart.

    Returns:
        (nodes (N + 1, 3) [m], wrapped angle phi [rad]).

    Raises:
        ValueError: the tether is too short to wind 3 pi / 2.
    """
    from tetherperch.twin.model import segment_lengths_m

    t = sc.tether
    lengths = segment_lengths_m(sc)
    n = lengths.size
    arc = np.concatenate([[0.0], np.cumsum(lengths)])
    free_want = sc.flip.start_distance_fraction * t.length_m
    k0 = int(np.argmin(np.abs(arc - free_want)))  # the node at the bottom of the branch
    free = float(arc[k0])
    rc = sc.branch.radius_m + t.radius_m + _CLEARANCE_M
    wound = lengths[k0:]  # may all lie on the helix, the weight's capsule too
    big_r = math.hypot(rc, 0.5 * float(wound.max())) if wound.size else rc
    chord = 2.0 * np.arcsin(0.5 * wound / big_r)  # angle each capsule spans on the helix
    turned = np.cumsum(chord)
    # the end in [pi, 3 pi / 2) of the last turn the rope reaches (angles from +y)
    end_max = -0.5 * math.pi + (float(turned[-1]) if wound.size else 0.0)
    lo = math.pi + 2.0 * math.pi * math.floor((end_max - math.pi) / (2.0 * math.pi))
    end = min(end_max, lo + 0.5 * math.pi)
    if not wound.size or lo < math.pi - 1e-9:
        need = free + 1.5 * math.pi * big_r
        raise ValueError(
            f"tether.length_m = {t.length_m!r}: too short to wind the start wrap "
            f"(needs about {need:.3f} m)"
        )
    pitch = 4.0 * t.radius_m + 2.0 * _CLEARANCE_M  # x advance per turn
    # level run to the bottom of the helix, ending at y = 0
    nodes = [np.array([0.0, arc[i] - free, -big_r]) for i in range(k0 + 1)]
    # the helix, capsule by capsule, while it stays within the end (its chords are shorter
    # than the quarter turn of the window, so the last node lies in it)
    psi = -0.5 * math.pi
    for c in chord:
        if psi + c > end + 1e-9:
            break
        psi += c
        x = pitch * (psi + 0.5 * math.pi) / (2.0 * math.pi)
        nodes.append(np.array([x, big_r * math.cos(psi), big_r * math.sin(psi)]))
    # the rest hangs straight down from the last node
    for i in range(len(nodes) - 1, n):
        nodes.append(nodes[-1] + np.array([0.0, 0.0, -lengths[i]]))
    out = np.array(nodes)
    # helix chords are a little longer than l when x advances; renormalise every link
    for i in range(1, n + 1):
        d = out[i] - out[i - 1]
        out[i] = out[i - 1] + d * (lengths[i - 1] / np.linalg.norm(d))
    return out, psi + 0.5 * math.pi


def spare_wrap_m(sc: Scenario, wound: float) -> float:
    """Rope that may slide off the branch before fewer turns stay wound than the capstan
    needs to hold the drone (``design_summary().wraps_to_hold``, Euler-Eytelwein) [m]; <= 0
    when the wrap is already too short."""
    from tetherperch.kit.design import design_summary

    need = design_summary(sc).wraps_to_hold
    rc = sc.branch.radius_m + sc.tether.radius_m
    return (wound - need) * 2.0 * math.pi * rc if math.isfinite(need) else 0.0
