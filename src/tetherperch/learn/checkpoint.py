"""Training checkpoints that hold no pickle and survive being killed (docs/security.md).

A checkpoint is a folder ``OUT/checkpoint/``:

    policy.safetensors      SB3's SAC policy: actor, critics and target critics
    optimizers.safetensors  the Adam moments (actor, critic, entropy) and log_ent_coef
    replay_buffer.npz       the replay buffer's arrays, read with allow_pickle=False
    pending.safetensors     the actors whose strike screens wait (``learn.callbacks.Pending``)
                            and those of the evaluations due (``learn.callbacks.Due``,
                            names ``due/K/...``), only when there are some
    state.json              run state: steps, seed, the Scenario, history, the waiting
                            screens, the due evaluations' steps, the optimizers'
                            hyper-parameters, and the size of each file above

Saving writes a whole new folder ``checkpoint.new/`` (each file fsynced, ``state.json``
last), then swaps it in: ``checkpoint`` -> ``checkpoint.old``, ``checkpoint.new`` ->
``checkpoint``, and removes the old one. A kill at any moment leaves at least one complete
folder (its state.json parses and every file has the size it lists); :func:`find_checkpoint`
takes the complete one with the most steps, and :func:`settle` finishes a swap a kill cut.
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from tetherperch.config import Scenario
from tetherperch.errors import UserError
from tetherperch.io import atomic_path, fsync_dir, write_text_atomic

__all__ = [
    "CHECKPOINT",
    "FORMAT",
    "MAX_STATE_BYTES",
    "find_checkpoint",
    "load_checkpoint",
    "load_pending",
    "save_checkpoint",
    "scenario_diff",
    "scenario_from_state",
    "settle",
]

FORMAT = "tetherperch-checkpoint/1"
#: [learn] values of a run stored before the key existed: what that run did
_BEFORE_THE_KEY = {"dropout_position": "held", "polish_generations": 0, "backend": "torch"}
CHECKPOINT = "checkpoint"
STATE = "state.json"
FILES = ("policy.safetensors", "optimizers.safetensors", "replay_buffer.npz")
PENDING = "pending.safetensors"  # listed in the state's files only when written
MAX_STATE_BYTES = 64 * 2**20  # the history of a long run is < 1 MB
_NEW, _OLD = ".new", ".old"


def _complete_state(folder: Path) -> dict[str, Any] | None:
    """The state of a complete checkpoint folder, else None (never raises)."""
    try:
        path = folder / STATE
        if not path.is_file() or path.stat().st_size > MAX_STATE_BYTES:
            return None
        state = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(state, dict) or state.get("format") != FORMAT:
            return None
        sizes = state["files"]
        names = set(FILES) | ({PENDING} & set(sizes))
        if any((folder / n).stat().st_size != int(sizes[n]) for n in names):
            return None
        return state
    except (OSError, ValueError, KeyError, TypeError, RecursionError, UnicodeDecodeError):
        return None


def find_checkpoint(out: str | Path) -> tuple[Path, dict[str, Any]] | None:
    """The complete checkpoint of a run folder with the most steps, and its state; or None."""
    out = Path(out)
    found = []
    for name in (CHECKPOINT, CHECKPOINT + _NEW, CHECKPOINT + _OLD):
        state = _complete_state(out / name)
        if state is not None and isinstance(state.get("num_timesteps"), int):
            found.append((state["num_timesteps"], name != CHECKPOINT, out / name, state))
    if not found:
        return None
    _, _, folder, state = max(found, key=lambda f: (f[0], not f[1]))
    return folder, state


def settle(out: str | Path) -> None:
    """Finish what a kill interrupted: the best complete checkpoint becomes ``checkpoint``."""
    out = Path(out)
    best = find_checkpoint(out)
    main = out / CHECKPOINT
    if best is not None and best[0] != main:
        if main.exists():
            shutil.rmtree(main)
        os.replace(best[0], main)
        fsync_dir(out)
    for leftover in (out / (CHECKPOINT + _NEW), out / (CHECKPOINT + _OLD)):
        if leftover.exists():
            shutil.rmtree(leftover)


def _optimizer_parts(name: str, opt) -> tuple[dict[str, Any], dict[str, Any]]:
    """An optimizer's tensors (by ``name/param/key``) and the rest of its state (JSON)."""
    sd = opt.state_dict()
    tensors, scalars = {}, {}
    for pid, st in sd["state"].items():
        for key, v in st.items():
            if hasattr(v, "detach"):
                tensors[f"{name}/{pid}/{key}"] = v.detach().cpu().contiguous()
            else:
                scalars[f"{pid}/{key}"] = v
    return tensors, {"param_groups": sd["param_groups"], "scalars": scalars}


def _optimizers(model) -> dict[str, Any]:
    opts = {"actor": model.actor.optimizer, "critic": model.critic.optimizer}
    if getattr(model, "ent_coef_optimizer", None) is not None:
        opts["ent_coef"] = model.ent_coef_optimizer
    return opts


def _restore_optimizer(opt, name: str, tensors: dict[str, Any], meta: dict[str, Any]) -> None:
    state: dict[int, dict[str, Any]] = {}
    for key, v in tensors.items():
        owner, _, rest = key.partition("/")
        if owner == name:
            pid, _, k = rest.partition("/")
            state.setdefault(int(pid), {})[k] = v
    for key, v in meta["scalars"].items():
        pid, k = key.split("/")
        state.setdefault(int(pid), {})[k] = v
    opt.load_state_dict({"state": state, "param_groups": meta["param_groups"]})


def save_checkpoint(
    out: str | Path, model, run_state: dict[str, Any], pending: dict[str, Any] | None = None
) -> Path:
    """Write the model, its optimizers, its replay buffer, the pending screens' actors
    (``pending``, tensors by name) and ``run_state`` as a new checkpoint of ``out``; the
    previous one stays until this one is complete."""
    from safetensors.torch import save_file

    out = Path(out)
    new = out / (CHECKPOINT + _NEW)
    if new.exists():
        shutil.rmtree(new)
    new.mkdir(parents=True)
    opt_tensors, opt_meta = {}, {}
    for name, opt in _optimizers(model).items():
        t, m = _optimizer_parts(name, opt)
        opt_tensors.update(t)
        opt_meta[name] = m
    if getattr(model, "log_ent_coef", None) is not None:
        opt_tensors["log_ent_coef"] = model.log_ent_coef.detach().cpu().contiguous()
    policy = {k: v.detach().cpu().contiguous() for k, v in model.policy.state_dict().items()}
    parts = [("policy.safetensors", policy), ("optimizers.safetensors", opt_tensors)]
    if pending:
        # a copy each: safetensors refuses tensors that share memory (views of one array)
        parts.append((PENDING, {k: v.detach().cpu().clone() for k, v in pending.items()}))
    for name, tensors in parts:
        with atomic_path(new / name) as tmp:
            save_file(tensors, str(tmp))
    with atomic_path(new / "replay_buffer.npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **model.replay_buffer.arrays())
    state = {
        "format": FORMAT,
        **run_state,
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "optimizers": opt_meta,
        "files": {n: (new / n).stat().st_size for n in (*FILES, PENDING) if (new / n).exists()},
    }
    write_text_atomic(new / STATE, json.dumps(state, indent=1, allow_nan=True))
    fsync_dir(new)
    main, old = out / CHECKPOINT, out / (CHECKPOINT + _OLD)
    if main.exists():
        if old.exists():
            shutil.rmtree(old)
        os.replace(main, old)
    os.replace(new, main)
    fsync_dir(out)
    if old.exists():
        shutil.rmtree(old)
    return main


def load_checkpoint(folder: Path, state: dict[str, Any], model) -> None:
    """Load a checkpoint folder's weights, optimizers, buffer and counters into ``model``
    (a fresh SAC of the run's Scenario).

    Raises:
        ValueError: the files do not fit the model (another run's, or edited).
    """
    from safetensors.torch import load_file

    model.policy.load_state_dict(load_file(str(folder / "policy.safetensors")), strict=True)
    opt_tensors = load_file(str(folder / "optimizers.safetensors"))
    for name, opt in _optimizers(model).items():
        _restore_optimizer(opt, name, opt_tensors, state["optimizers"][name])
    if "log_ent_coef" in opt_tensors:
        model.log_ent_coef.data.copy_(opt_tensors["log_ent_coef"])
    with np.load(folder / "replay_buffer.npz", allow_pickle=False) as arrays:
        model.replay_buffer.restore({k: arrays[k] for k in arrays.files})
    model.num_timesteps = int(state["num_timesteps"])
    model._n_updates = int(state["n_updates"])
    model._episode_num = int(state["episode_num"])


def load_pending(folder: Path, state: dict[str, Any]) -> dict[str, Any]:
    """The pending screens' actors a checkpoint folder holds, by name ({} when none)."""
    from safetensors.torch import load_file

    return load_file(str(folder / PENDING)) if PENDING in state["files"] else {}


def scenario_from_state(state: dict[str, Any], option: str = "--resume") -> Scenario:
    """The Scenario a checkpoint's run was trained with.

    Raises:
        UserError: the stored Scenario is not a valid one.
    """
    try:
        d = dict(state["scenario"])
        name = str(d.pop("name"))
        learn = d.get("learn")
        if isinstance(learn, dict):
            # keys stored before they existed: what those runs did (no polish; frames held)
            d["learn"] = {**_BEFORE_THE_KEY, **learn}
        return Scenario(name=name).with_values(**d)
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(
            f"{option}: the checkpoint's Scenario is not valid ({exc}); expected the one "
            f"tetherperch train stored"
        ) from None


def scenario_state(sc: Scenario) -> dict[str, Any]:
    """A Scenario as a checkpoint stores it (``scenario_from_state`` reads it back)."""
    return {"name": sc.name, **sc.to_dict()}


def scenario_diff(a: Scenario, b: Scenario) -> list[tuple[str, Any, Any]]:
    """The fields where two Scenarios differ: (section.key, a's value, b's value)."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for sec in da:
        for key, va in da[sec].items():
            vb = db[sec][key]
            same = va == vb or (
                isinstance(va, float)
                and isinstance(vb, float)
                and math.isnan(va)
                and math.isnan(vb)
            )
            if not same:
                out.append((f"{sec}.{key}", va, vb))
    return out
