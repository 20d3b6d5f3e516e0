"""The flip's two rewards as printed in the paper (§III-B), and their weighted sum.

R1 (imitation) follows the constant-roll-rate baseline; R2 (exploration) rewards progress
towards the final point. The total is ``w1 R1 + w2 R2`` with weights a training run changes
while it runs (Fig. 4); the env holds them, these functions take them as arguments.

Readings of the paper taken here (docs/assumptions.md):
- Every quantity is evaluated on the state a step arrives in (time t = the new time); the
  distance changes are from the state before the step to that state.
- s'_alpha is the roll the baseline has at the same time (its roll after the same number of
  steps, lag and rate limit included), so the baseline itself scores I = 30 every step.
- Delta X_target is the progress towards the final point (previous distance minus new
  distance: positive when getting closer), so the -0.005 m makes slow progress cost reward.
- Delta X_branch (near the final point, d_target <= d_drone) is the increase of the
  distance from the branch: settling down into the lowest point, the tether taut, is
  rewarded; rising towards the branch (a slack tether) is penalised.
- R_L is R2 of the previous step of the same episode (0 at reset): R2 is the running sum of
  its increments, a potential that grows with the progress made so far.
- The near case is latched: once d_target / d_drone <= 1 has held at one step of an episode,
  every later step of that episode takes the near case (:func:`near_case`). The text says R2
  rewards "permanently moving towards the final position"; read per step, the two cases'
  potentials (50 / l_r per metre towards the final point, 100 / d_drone per metre away from
  the branch) disagree at the boundary, and bobbing across it raises R2 without end
  (docs/learning.md). Latched, each case telescopes, so R2 depends on where the drone is and
  how long the far phase took, never on the path: no cycle earns reward.
- l_r is the whole tether length, d_drone the drone's diagonal (Table I).
"""

from __future__ import annotations

import numpy as np

from tetherperch.flip.kernel_shared import select, shared

__all__ = [
    "R1_GAIN",
    "R1_MAX",
    "R1_ROLL_CAP_RAD",
    "R2_FAR_GAIN",
    "R2_MIN_PROGRESS_M",
    "R2_NEAR_GAIN",
    "imitation_term",
    "near_case",
    "r1",
    "r2",
    "time_decay",
    "total_reward",
    "weighted",
]

# The constants printed in the paper's reward definitions (§III-B).
R1_GAIN = 3.0e5  # I = 3e5 (0.1 - min(|s_a - s'_a|, 0.1))^4
R1_ROLL_CAP_RAD = 0.1
R1_MAX = R1_GAIN * R1_ROLL_CAP_RAD**4  # 30: R1 of a step on the baseline's roll
R2_MIN_PROGRESS_M = 0.005  # (Delta X_target - 0.005) / l_r * 50
R2_FAR_GAIN = 50.0
R2_NEAR_GAIN = 100.0  # Delta X_branch / d_drone * 100

# Each function below is @shared (flip.kernel_shared): the compiled step (flip.kernel) calls
# it on one env's scalars, the numpy callers on arrays, with the same bits.


@shared
def imitation_term(roll_rad, baseline_roll_rad):
    """I(s, a) = 3e5 (0.1 - min(|s_alpha - s'_alpha|, 0.1))^4; at most 30 (§III-B)."""
    gap = np.minimum(np.abs(roll_rad - baseline_roll_rad), R1_ROLL_CAP_RAD)
    return R1_GAIN * np.power(R1_ROLL_CAP_RAD - gap, 4.0)


@shared
def time_decay(t_s, t_max_s: float, t_i_s: float):
    """M(t) = (t_max - t) / (t_max - t_I): 1 at t_I, 0 at t_max (§III-B)."""
    return (t_max_s - t_s) / (t_max_s - t_i_s)


@shared
def r1(roll_rad, baseline_roll_rad, t_s, t_max_s: float, t_i_s: float):
    """R1 = I for t <= t_I, I M(t) after (§III-B)."""
    i = imitation_term(roll_rad, baseline_roll_rad)
    return select(t_s <= t_i_s, i, i * time_decay(t_s, t_max_s, t_i_s))


@shared
def near_case(d_target_m, drone_size_m: float, reached=None):
    """Whether R2 takes its near case: d_target / d_drone <= 1 now, or at an earlier step.

    The printed condition (§III-B) with the latch read in this module's docstring.

    Args:
        d_target_m: distance to the final point after the step (N,).
        drone_size_m: d_drone.
        reached: (N,) bool, the near case was taken at an earlier step of the episode
            (None: never, the printed condition alone).
    """
    near = d_target_m / drone_size_m <= 1.0
    return near if reached is None else near | reached


@shared
def r2(
    r_last,
    d_target_prev_m,
    d_target_m,
    d_branch_prev_m,
    d_branch_m,
    rope_length_m: float,
    drone_size_m: float,
    near_reached=None,
):
    """R2 as printed (§III-B), read as documented in this module.

    R2 = R_L + (Delta X_target - 0.005) / l_r * 50     for d_target / d_drone > 1,
    R2 = R_L + Delta X_branch / d_drone * 100          otherwise (and ever after: latched).

    Args:
        r_last: R_L, R2 of the previous step (0 at reset) (N,).
        d_target_prev_m, d_target_m: distance to the final point before/after the step (N,).
        d_branch_prev_m, d_branch_m: distance to the branch axis before/after the step (N,).
        rope_length_m: l_r, the tether length.
        drone_size_m: d_drone, the drone's diagonal.
        near_reached: (N,) bool, the near case was taken at an earlier step of this episode
            (:func:`near_case`); None: no latch (the per-step condition alone).
    """
    progress = d_target_prev_m - d_target_m
    far = r_last + (progress - R2_MIN_PROGRESS_M) / rope_length_m * R2_FAR_GAIN
    near = r_last + (d_branch_m - d_branch_prev_m) / drone_size_m * R2_NEAR_GAIN
    return select(near_case(d_target_m, drone_size_m, near_reached), near, far)


@shared
def weighted(r1_value, r2_value, w1, w2):
    """w1 R1 + w2 R2."""
    return w1 * r1_value + w2 * r2_value


def total_reward(r1_value: np.ndarray, r2_value: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """w1 R1 + w2 R2 with per-env weights ``weights`` (N, 2)."""
    return weighted(r1_value, r2_value, weights[:, 0], weights[:, 1])
