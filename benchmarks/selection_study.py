"""Would finer evaluation or an averaged actor keep a model meeting every target? (issue 19)

Two steps, per seed:

  PYTHONPATH=src .venv/bin/python benchmarks/selection_study.py train SEED DIR
  PYTHONPATH=src .venv/bin/python benchmarks/selection_study.py select SEED DIR

``train`` is ``tetherperch train --seed SEED`` at the defaults (the same bits: the snapshots
only read the weights) that also saves, about every 1000 steps, the actor and exponential
moving averages of it (horizons of 250, 1000 and 4000 SAC updates) in ``DIR/snap``.
``select`` replays ``learn.callbacks.EvalCallback``'s choice (64 + 64 flips, the confirmation
on 500 + 500, the 10 000-flip strike check, the score) over streams of those snapshots:
the actor every 2000 steps, the averages every 2000 and 10 000 steps, and the actor and the
1000-update average side by side every 10 000 steps; it then flies each stream's kept model
on the card's 500 + 500 flips and 10 000 randomised ones (seeds 0..). Prints one JSON line
per stream and writes ``DIR/selection.json``. BENCHMARKS.md has the table.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from types import SimpleNamespace

import torch

HORIZONS = (250, 1000, 4000)  # SAC updates


def train(seed: int, out: Path) -> None:
    """The default run of ``seed`` into ``out``, with the snapshots in ``out/snap``."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    from tetherperch.config import load_scenario
    from tetherperch.learn import train as tr
    from tetherperch.learn.callbacks import CheckpointCallback
    from tetherperch.learn.weights import actor_tensors, save_policy

    sc = load_scenario("paper")
    updates, envs = sc.learn.gradient_steps, sc.learn.n_envs  # per env step of n_envs

    class Snapshots(BaseCallback):
        def __init__(self, folder: Path, meta) -> None:
            super().__init__()
            self.folder, self.meta, self.ema = folder, meta, None

        def _on_step(self) -> bool:
            cur = {k: v.clone() for k, v in actor_tensors(self.model.policy.actor).items()}
            if self.ema is None:
                self.ema = {h: {k: v.clone() for k, v in cur.items()} for h in HORIZONS}
            for h in HORIZONS:
                a = updates / h
                for k, v in cur.items():
                    self.ema[h][k].mul_(1.0 - a).add_(v, alpha=a)
            t = int(self.num_timesteps)
            if t % 1000 < envs:  # the first step past each 1000
                save_policy(cur, self.meta, self.folder / f"{t:06d}_raw.safetensors")
                for h, w in self.ema.items():
                    save_policy(w, self.meta, self.folder / f"{t:06d}_ema{h}.safetensors")
            return True

    run = tr.open_run(sc, out, None, seed, False, False)
    folder = out / "snap"
    folder.mkdir(parents=True, exist_ok=True)
    checkpoints = CheckpointCallback(sc.learn.checkpoint_interval, lambda: tr._save(run))
    callbacks = CallbackList(
        [run.curriculum, run.evaluator, checkpoints, run.timer, Snapshots(folder, run.meta)]
    )
    run.model.learn(run.total, callback=callbacks, reset_num_timesteps=False, progress_bar=False)
    tr.finish(run, False)


STREAMS = {  # name -> (kinds, every N thousand steps)
    "average 1000 updates, every 10 k": (("ema1000",), 10),
    "average 4000 updates, every 10 k": (("ema4000",), 10),
    "actor and average 1000, every 10 k": (("raw", "ema1000"), 10),
    "actor, every 2 k": (("raw",), 2),
    "average 1000 updates, every 2 k": (("ema1000",), 2),
}


def _replay(files: list[tuple[int, Path]], sc, scored, ref) -> tuple[tuple | None, int]:
    """EvalCallback's choice over ``files`` (time order): (the kept (step, path), checks)."""
    from tetherperch.learn import callbacks as cb_mod
    from tetherperch.learn.weights import load_policy

    lc, kept, now = sc.learn, [None], [None]
    cb = cb_mod.EvalCallback(
        scored, ref, 10**9, lc.eval_episodes, lambda: kept.__setitem__(0, now[0]),
        confirm_episodes=lc.confirm_episodes, strike_check_episodes=lc.strike_check_episodes,
    )  # fmt: skip
    log = SimpleNamespace(record=lambda *a, **k: None)
    for t, p in files:
        actor = SimpleNamespace(actor=load_policy(p))
        cb.model = SimpleNamespace(policy=actor, logger=log, num_timesteps=t)
        cb.num_timesteps, now[0] = t, (t, p)
        cb.evaluate()
    return kept[0], sum(1 for r in cb.history if r.strike_check_episodes)


def _card(sc, path: Path) -> dict:
    """The kept model on the card's 500 + 500 flips and 10 000 randomised ones (the table
    of ``benchmarks/train_flip.py``)."""
    from train_flip import _kept_model_table

    table, met, strikes = _kept_model_table(
        sc, SimpleNamespace(best_path=path), SimpleNamespace(episodes=500, strike_episodes=10_000)
    )
    nom = table["nominal"]
    return {
        "return_ratio": nom["ratios"]["mean_return"],
        "energy_ratio": nom["ratios"]["mean_energy_j"],
        "randomised_success": table["randomised"]["policy"]["success_rate"],
        "strikes_10000": strikes,
        "all_targets": all(met.values()),
    }


def select(seed: int, out: Path) -> None:
    """Each stream's kept model and how it does on the card's flips."""
    from tetherperch.config import load_scenario
    from tetherperch.flip.baseline import BaselineController
    from tetherperch.learn.callbacks import evaluate_pair
    from tetherperch.learn.train import final_scenario

    sc = load_scenario("paper")
    scored = final_scenario(sc)
    ref = evaluate_pair(scored, BaselineController.from_scenario(sc), sc.learn.eval_episodes)
    snaps = []
    for p in sorted((out / "snap").glob("*.safetensors")):
        t, kind = p.stem.split("_")
        snaps.append((int(t), kind, p))
    results = {}
    for name, (kinds, every) in STREAMS.items():
        t0 = time.perf_counter()
        files = [(t, p) for t, k, p in snaps if k in kinds and (t // 1000) % every == 0]
        kept, checks = _replay(files, sc, scored, ref)
        results[name] = {
            "seed": seed,
            "evaluations": len(files),
            "strike_checks": checks,
            "kept": None if kept is None else kept[1].name,
            "card": None if kept is None else _card(sc, kept[1]),
            "wall_s": time.perf_counter() - t0,
        }
        print(json.dumps({name: results[name]}), flush=True)
    (out / "selection.json").write_text(json.dumps(results, indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("step", choices=("train", "select"))
    ap.add_argument("seed", type=int)
    ap.add_argument("out", type=Path)
    args = ap.parse_args()
    torch.set_num_threads(1)
    (train if args.step == "train" else select)(args.seed, args.out)


if __name__ == "__main__":
    main()
