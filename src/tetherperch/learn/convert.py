"""Convert one's own stable-baselines3 SAC ``.zip`` into the weights-only policy format.

This is the one place tetherperch reads a file that is not safe to open from a stranger
(docs/security.md). It reads only the zip's ``policy.pth``, with torch's weights-only
unpickler (``torch.load(weights_only=True)``: tensors and plain containers, no classes), and
never the ``data`` entry whose ``:serialized:`` fields SB3 itself would unpickle. The command
asks for ``--trust-this-file`` all the same: pickle is pickle, and the converted file is
only as right as the zip.
"""

from __future__ import annotations

import io
import pickle
import warnings
import zipfile
from pathlib import Path

import torch

from tetherperch.errors import UserError

__all__ = ["sb3_zip_actor"]

MAX_PTH_BYTES = 256 * 2**20  # SB3's policy.pth of a 2 x 256 SAC is ~1.5 MB


def sb3_zip_actor(path: str | Path, option: str = "--zip") -> tuple[dict, tuple[int, ...]]:
    """The SAC actor's deterministic tensors in an SB3 zip, and its hidden sizes.

    Raises:
        UserError: not a zip, no policy.pth, or no SAC actor in it.
    """
    p = Path(path)
    try:
        with zipfile.ZipFile(p) as z:
            info = z.getinfo("policy.pth")
            if info.file_size > MAX_PTH_BYTES:
                raise ValueError(f"policy.pth of {info.file_size} bytes")
            raw = z.read(info)
        with warnings.catch_warnings():  # torch warns of protocols it may not support
            warnings.simplefilter("ignore")
            sd = torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
        if not isinstance(sd, dict):
            raise ValueError("policy.pth is not a state dict")
        tensors = {
            k.removeprefix("actor."): v
            for k, v in sd.items()
            if k.startswith(("actor.latent_pi.", "actor.mu."))
        }
        layers = sorted(
            int(k.split(".")[1]) for k in tensors if k.startswith("latent_pi.") and "weight" in k
        )
        hidden = tuple(int(tensors[f"latent_pi.{i}.weight"].shape[0]) for i in layers)
        if not hidden or "mu.weight" not in tensors:
            raise ValueError("no SAC actor")
    except (
        OSError,
        zipfile.BadZipFile,
        pickle.UnpicklingError,  # what the weights-only unpickler refuses
        KeyError,
        ValueError,
        RuntimeError,
        AttributeError,
        EOFError,
    ) as e:
        raise UserError(
            f"{option} {str(p)!r}: not a stable-baselines3 SAC zip ({e.__class__.__name__}); "
            f"expected a .zip saved by SAC.save"
        ) from None
    return tensors, hidden
