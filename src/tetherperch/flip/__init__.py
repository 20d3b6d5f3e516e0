"""The flip-over MDP (paper §III-B): the drone, tied to the branch by the wrapped tether,
rolls 180 degrees while it swings down under the branch, then cuts thrust and disarms.

- ``dynamics``: batched planar (y-z) physics, pure functions.
- ``checks``: the failure causes (rotors or body on the rope, drone on the branch, capstan slip).
- ``rules``: what the flight computer observes, the roll step of an action, the disarm test
  (the MDP and the twin's flip both call them).
- ``rewards``: R1 (imitation) and R2 (exploration) exactly as printed, and their weighted sum.
- ``env``: the batched core, the gymnasium Env / VectorEnv (``tetherperch/Flip-v0``).
- ``drawing``: the roll-plane drawing of the env's frames and of Fig. 7 (matplotlib on demand).
- ``sb3``: the stable-baselines3 VecEnv over the same core (imports torch; load on demand).
- ``baseline``: the constant-roll-rate baseline controller.
- ``controllers``: controllers by name (a Protocol and a registry; learn registers its policy).
- ``evaluate``: run a controller on a seeded batch; success rate, return, energy, tension.
- ``strikes``: a controller's propeller strikes, each flip flown only until it disarms (the
  training's strike check).
- ``randomize``, ``rng``: the per-episode domain draws and the counter-based random streams.
"""

from __future__ import annotations

ENV_ID = "tetherperch/Flip-v0"

__all__ = ["ENV_ID", "register_envs"]


def register_envs() -> None:
    """Register ``tetherperch/Flip-v0`` with gymnasium (idempotent; imports gymnasium and
    the flip's dynamics, not the envs).

    ``max_episode_steps`` is the paper preset's t_max x control rate (500); a Scenario with
    another count passes its own to ``gym.make`` (docs/flip.md, "Rendering").
    """
    import gymnasium as gym

    if ENV_ID in gym.registry:
        return
    from tetherperch.config import load_scenario
    from tetherperch.flip.dynamics import FlipParams

    gym.register(
        id=ENV_ID,
        entry_point="tetherperch.flip.env:FlipEnv",
        vector_entry_point="tetherperch.flip.env:FlipVectorEnv",
        max_episode_steps=FlipParams.from_scenario(load_scenario("paper")).n_steps,
    )
