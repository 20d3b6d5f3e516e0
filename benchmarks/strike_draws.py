"""Where a flip controller's propeller strikes fall in the randomisation's draws (issue 19).

Run: ``.venv/bin/python benchmarks/strike_draws.py [--policy PATH] [--episodes 10000] [--json]``.

Flies ``--episodes`` randomised flips with the seeds of training's strike check
(``learn.callbacks.STRIKE_SEED``), counts the ``propeller_tether`` failures, and gives the
strike rate per 1000 flips in each quarter of every per-episode draw of ``flip.randomize``
(the quarters of the drawn values, lowest first) and of the thrust-to-weight scale
(thrust scale / mass scale). A draw whose quarters differ by far is one the strikes follow.
The policy defaults to the shipped one; training's would-be bests that struck are what it
is for (``benchmarks/selection_study.py train SEED DIR`` keeps their actors in ``DIR/snap``).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass

import numpy as np

from tetherperch.config import Scenario, load_scenario
from tetherperch.flip.checks import FAILURE_CAUSES
from tetherperch.flip.env import FlipCore
from tetherperch.flip.evaluate import run_episodes
from tetherperch.learn.callbacks import STRIKE_SEED
from tetherperch.learn.policy import PolicyController, shipped_policy_path
from tetherperch.report.flip_outputs import scored_scenario

DRAWS = (
    "free_length_scale",
    "thrust_scale",
    "mass_kg",
    "position_noise_std_m",
    "attitude_lag_s",
    "dropout_budget_steps",
)
STRIKE = FAILURE_CAUSES.index("propeller_tether")


@dataclass(frozen=True)
class DrawRow:
    """Strike rates per 1000 flips in the four quarters of one draw."""

    draw: str
    edges: list[float]  # the quarters' bounds: min, 25 %, 50 %, 75 %, max
    strikes_per_1000: list[float]


def drawn_values(sc: Scenario, keys: np.ndarray) -> dict[str, np.ndarray]:
    """Each episode's draws (the ones ``run_episodes(randomize=True)`` flies), by name."""
    core = FlipCore(sc, len(keys), True)
    core.reset(seeds=[int(k) for k in keys])
    d = core.domain
    values = {name: getattr(d, name).astype(float) for name in DRAWS}
    values["thrust_to_weight_scale"] = d.thrust_scale / (d.mass_kg / sc.drone.mass_kg)
    return values


def quarter_rates(name: str, x: np.ndarray, struck: np.ndarray) -> DrawRow:
    """The strike rate in each quarter of ``x`` (ties at a bound go to the upper quarter)."""
    edges = np.quantile(x, [0.0, 0.25, 0.5, 0.75, 1.0])
    bins = np.clip(np.searchsorted(edges[1:4], x, side="right"), 0, 3)
    rates = [1e3 * float(struck[bins == q].mean()) if np.any(bins == q) else 0.0 for q in range(4)]
    return DrawRow(name, [round(float(e), 4) for e in edges], [round(r, 2) for r in rates])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default=None, help="a policy file (default: the shipped one)")
    ap.add_argument("--episodes", type=int, default=10_000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    sc = scored_scenario(load_scenario("paper"))
    keys = STRIKE_SEED + np.arange(args.episodes)
    policy = PolicyController.load(args.policy or shipped_policy_path())
    batch = run_episodes(sc, policy, keys, record=None, randomize=True)
    struck = batch.failure == STRIKE
    rows = [quarter_rates(n, x, struck) for n, x in drawn_values(sc, keys).items()]
    out = {
        "policy": args.policy or "shipped",
        "episodes": args.episodes,
        "strikes": int(struck.sum()),
        "success_rate": float(batch.success.mean()),
        "rows": [asdict(r) for r in rows],
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{out['policy']}: {out['strikes']} strikes in {args.episodes} randomised flips")
    for r in rows:
        rates = "  ".join(f"{v:6.2f}" for v in r.strikes_per_1000)
        print(f"  {r.draw:24s} strikes / 1000 by quarter: {rates}   (bounds {r.edges})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
