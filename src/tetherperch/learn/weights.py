"""The weights-only policy format: the actor's tensors in safetensors, its metadata as JSON.

A policy file is shared the way papers share checkpoints, so opening one must run no code.
stable-baselines3's ``.zip`` unpickles the ``:serialized:`` fields of its ``data`` (any of them
can run code on load); a ``.safetensors`` file is a JSON header and raw little-endian numbers,
read without pickle (docs/security.md). The file holds the deterministic actor of SAC
(§III-B) and nothing else:

- tensors ``latent_pi.0.weight`` (h1, 5), ``latent_pi.0.bias``, ... ``latent_pi.{2k}.*`` for
  each hidden layer (ReLU between them), ``mu.weight`` (1, h_last), ``mu.bias`` (1,), float32;
- the header's metadata key ``tetherperch``: a JSON object (:class:`PolicyMeta`): the format
  name, the observation order and its bounds, what the action means and its scale, the
  hidden sizes, the Scenario's hash and the versions it was trained with.

The action is ``tanh(mu(relu(... relu(W1 obs + b1) ...)))`` in [-1, 1]: SB3's deterministic
SAC action (the squashed Gaussian's mean), the roll set-point change over
``flip.max_roll_step_rad``. :class:`SafeActor` computes it with the same torch operations as
SB3's actor, so a converted policy flies bit for bit as the live one did.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tetherperch.errors import UserError
from tetherperch.io import write_bytes_atomic

__all__ = [
    "FORMAT",
    "MAX_POLICY_BYTES",
    "PolicyMeta",
    "SafeActor",
    "actor_tensors",
    "load_policy",
    "policy_meta",
    "save_policy",
    "scenario_sha256",
]

FORMAT = "tetherperch-policy/1"
META_KEY = "tetherperch"
MAX_POLICY_BYTES = 64 * 2**20  # an actor of 2 x 256 is 0.3 MB; 64 MiB bounds the read
MAX_HIDDEN = 4096  # learn.hidden_units' bound: no file makes us allocate more


@dataclass(frozen=True)
class PolicyMeta:
    """What a policy file says about itself (the JSON in its header)."""

    format: str
    obs_names: tuple[str, ...]
    obs_low: tuple[float, ...]
    obs_high: tuple[float, ...]
    action: str
    max_roll_step_rad: float
    hidden_units: tuple[int, ...]
    scenario_sha256: str
    versions: dict[str, str]
    source: str = ""  # how it was made: "tetherperch train", "converted from ..."

    def to_json(self) -> str:
        """The header's JSON (sorted keys)."""
        return json.dumps(asdict(self), sort_keys=True)


def scenario_sha256(sc) -> str:
    """SHA-256 of the Scenario's values (sorted JSON): which kit a policy was trained for."""
    blob = json.dumps({"name": sc.name, **sc.to_dict()}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()


def _versions() -> dict[str, str]:
    from tetherperch import __version__

    out = {"tetherperch": __version__, "torch": torch.__version__, "numpy": np.__version__}
    try:
        import stable_baselines3

        out["stable_baselines3"] = stable_baselines3.__version__
    except ImportError:
        pass
    return out


def policy_meta(sc, hidden_units: tuple[int, ...], source: str) -> PolicyMeta:
    """The metadata of an actor trained on Scenario ``sc``."""
    from tetherperch.flip.env import OBS_NAMES, FlipCore

    core = FlipCore(sc, 1)
    return PolicyMeta(
        format=FORMAT,
        obs_names=tuple(OBS_NAMES),
        obs_low=tuple(float(x) for x in core.obs_low),
        obs_high=tuple(float(x) for x in core.obs_high),
        action="roll set-point change / flip.max_roll_step_rad, in [-1, 1]",
        max_roll_step_rad=float(sc.flip.max_roll_step_rad),
        hidden_units=tuple(int(h) for h in hidden_units),
        scenario_sha256=scenario_sha256(sc),
        versions=_versions(),
        source=source,
    )


def actor_tensors(actor) -> dict[str, Any]:
    """The deterministic path of an SB3 SAC actor (``model.policy.actor``) as named tensors."""
    sd = actor.state_dict()
    keys = [k for k in sd if k.startswith(("latent_pi.", "mu."))]
    return {k: sd[k].detach().to("cpu").contiguous().clone() for k in keys}


def save_policy(tensors: dict[str, Any], meta: PolicyMeta, path: str | Path) -> Path:
    """Write a policy file (atomically). ``tensors``: :func:`actor_tensors`."""
    from safetensors.torch import save

    _check_tensors(tensors, meta, str(path))
    blob = save(dict(tensors), metadata={META_KEY: meta.to_json()})
    path = Path(path)
    write_bytes_atomic(path, blob)
    return path


class _NotAPolicyError(ValueError):
    """Why a file is not a policy (becomes one UserError line)."""


def _meta_from_json(text: str) -> PolicyMeta:
    try:
        d = json.loads(text)
    except (ValueError, RecursionError):
        raise _NotAPolicyError("its metadata is not JSON") from None
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise _NotAPolicyError(f"its metadata's format is not {FORMAT!r}")
    try:
        meta = PolicyMeta(
            format=d["format"],
            obs_names=tuple(str(n) for n in d["obs_names"]),
            obs_low=tuple(float(x) for x in d["obs_low"]),
            obs_high=tuple(float(x) for x in d["obs_high"]),
            action=str(d["action"]),
            max_roll_step_rad=float(d["max_roll_step_rad"]),
            hidden_units=tuple(int(h) for h in d["hidden_units"]),
            scenario_sha256=str(d["scenario_sha256"]),
            versions={str(k): str(v) for k, v in dict(d["versions"]).items()},
            source=str(d.get("source", "")),
        )
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise _NotAPolicyError(
            f"its metadata lacks or mistypes a field ({exc.__class__.__name__})"
        ) from None
    _check_meta(meta)
    return meta


def _check_meta(meta: PolicyMeta) -> None:
    from tetherperch.flip.env import OBS_NAMES

    if meta.obs_names != tuple(OBS_NAMES):
        raise _NotAPolicyError(
            f"it observes {list(meta.obs_names)}, not the flip's {list(OBS_NAMES)}"
        )
    if len(meta.obs_low) != len(OBS_NAMES) or len(meta.obs_high) != len(OBS_NAMES):
        raise _NotAPolicyError("its observation bounds do not have 5 numbers")
    if not 1 <= len(meta.hidden_units) <= 8 or not all(
        1 <= h <= MAX_HIDDEN for h in meta.hidden_units
    ):
        raise _NotAPolicyError(
            f"hidden sizes {list(meta.hidden_units)}: expected 1-8 layers of 1-4096"
        )
    if not (math.isfinite(meta.max_roll_step_rad) and meta.max_roll_step_rad > 0):
        raise _NotAPolicyError(
            f"max_roll_step_rad {meta.max_roll_step_rad}: expected a positive number"
        )


def _expected_shapes(meta: PolicyMeta) -> dict[str, tuple[int, ...]]:
    shapes: dict[str, tuple[int, ...]] = {}
    width = len(meta.obs_names)
    for i, h in enumerate(meta.hidden_units):
        shapes[f"latent_pi.{2 * i}.weight"], shapes[f"latent_pi.{2 * i}.bias"] = (h, width), (h,)
        width = h
    shapes["mu.weight"], shapes["mu.bias"] = (1, width), (1,)
    return shapes


def _check_tensors(tensors: dict[str, Any], meta: PolicyMeta, where: str) -> None:
    want = _expected_shapes(meta)
    if set(tensors) != set(want):
        extra, missing = sorted(set(tensors) - set(want)), sorted(set(want) - set(tensors))
        raise _NotAPolicyError(
            f"tensors do not match its hidden sizes (extra {extra}, missing {missing})"
        )
    for k, shape in want.items():
        t = tensors[k]
        if t.dtype != torch.float32 or tuple(t.shape) != shape:
            raise _NotAPolicyError(
                f"tensor {k} is {t.dtype} {tuple(t.shape)}; expected float32 {shape}"
            )
        if not bool(torch.isfinite(t).all()):
            raise _NotAPolicyError(f"tensor {k} holds NaN or inf")


class SafeActor(torch.nn.Module):
    """SAC's deterministic actor from a policy file: ``tanh(mu(relu-MLP(obs[..., :5])))``."""

    def __init__(self, tensors: dict[str, torch.Tensor], meta: PolicyMeta) -> None:
        super().__init__()
        layers: list[torch.nn.Module] = []
        width = len(meta.obs_names)
        # on the meta device: no random initialisation, so loading leaves torch's RNG alone
        for h in meta.hidden_units:
            layers += [torch.nn.Linear(width, h, device="meta"), torch.nn.ReLU()]
            width = h
        self.latent_pi = torch.nn.Sequential(*layers)
        self.mu = torch.nn.Linear(width, 1, device="meta")
        # copies in torch's own 64-byte-aligned memory: BLAS rounds by its operands'
        # alignment, so where a file (or a flat vector of weights) held them must not move
        # a flight's numbers (tests/test_learn_policy.py)
        own = {k: t.detach().clone() for k, t in tensors.items()}
        self.load_state_dict(own, strict=True, assign=True)
        self.requires_grad_(False)
        self.eval()
        self.meta, self.obs_dim = meta, len(meta.obs_names)

    def forward(self, obs: torch.Tensor, deterministic: bool = True) -> torch.Tensor:
        """Actions (N, 1) for observations (N, >= 5); always the mean (deterministic)."""
        return torch.tanh(self.mu(self.latent_pi(obs[..., : self.obs_dim])))

    def tensors(self) -> dict[str, torch.Tensor]:
        """Its weights by name (:func:`save_policy`)."""
        return {k: v.detach().clone() for k, v in self.state_dict().items()}


def load_policy(path: str | Path, option: str = "--controller policy:PATH") -> SafeActor:
    """Read a ``.safetensors`` policy: no pickle, bounded size, every field checked.

    Raises:
        UserError: missing, too large, not safetensors, or not a tetherperch flip policy.
    """
    from safetensors import SafetensorError, safe_open

    p = Path(path)
    try:
        size = os.stat(p).st_size
        if not p.is_file():
            raise _NotAPolicyError("it is not a regular file")
        if size > MAX_POLICY_BYTES:
            raise _NotAPolicyError(
                f"it is {size} bytes, over the {MAX_POLICY_BYTES} a policy may be"
            )
        with safe_open(str(p), framework="pt", device="cpu") as fh:
            meta = _meta_from_json((fh.metadata() or {}).get(META_KEY, "null"))
            want = _expected_shapes(meta)
            if set(fh.keys()) != set(want):
                raise _NotAPolicyError(f"its tensors {sorted(fh.keys())} are not the actor's")
            tensors = {k: fh.get_tensor(k) for k in want}
        _check_tensors(tensors, meta, str(p))
        return SafeActor(tensors, meta)
    except _NotAPolicyError as exc:
        msg = str(exc)
    except (SafetensorError, OSError, ValueError, RuntimeError) as exc:
        msg = f"not a safetensors file ({exc.__class__.__name__})"
    raise UserError(
        f"{option} {str(path)!r}: {msg}; expected a {FORMAT} .safetensors file from "
        f"tetherperch train or convert-policy"
    )
