"""Export a trained actor as ONNX for an onboard computer (the paper flew a Raspberry Pi 4).

The graph maps observations ``obs`` (batch, 5) float32 — (y, z, roll, vy, vz) as in
``flip.env`` — to the deterministic action ``action`` (batch, 1) in [-1, 1]: the roll
set-point change divided by ``flip.max_roll_step_rad``.

The model carries what a flight computer needs to use it right, as ONNX ``metadata_props``
(onnxruntime: ``InferenceSession(...).get_modelmeta().custom_metadata_map``), all strings,
lists as JSON (:func:`onnx_metadata`): ``obs_names``, ``obs_units``, ``obs_low``,
``obs_high`` (the observation in input order), ``action``, ``action_scale_rad_per_unit``,
``hidden_units``, ``policy_format`` (the weights file's format), ``onnx_io``,
``tetherperch_version`` (the exporter), ``trained_with`` (the versions in the weights file),
``scenario_sha256`` and ``source``. They come from the policy file's own metadata
(``learn.weights.PolicyMeta``), the one source of both.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tetherperch.errors import UserError
from tetherperch.io import write_bytes_atomic

if TYPE_CHECKING:
    from tetherperch.learn.weights import PolicyMeta

__all__ = ["MAX_ONNX_BYTES", "OnnxActor", "export_onnx", "onnx_actions", "onnx_metadata"]

OPSET = 17
MAX_ONNX_BYTES = 64 * 2**20  # the flip actor exports to ~0.3 MB; this bounds what is read
_STANDARD_DOMAINS = {"", "ai.onnx"}  # no custom operators: they would load native code


ONNX_IO = "obs (N, 5) float32 -> action (N, 1) float32 in [-1, 1]"


def onnx_metadata(meta: PolicyMeta) -> dict[str, str]:
    """The ONNX ``metadata_props`` of an actor with policy metadata ``meta`` (strings; lists
    and objects as JSON)."""
    from tetherperch import __version__
    from tetherperch.flip.env import OBS_NAMES, OBS_UNITS

    units = dict(zip(OBS_NAMES, OBS_UNITS, strict=True))
    return {
        "obs_names": json.dumps(list(meta.obs_names)),
        "obs_units": json.dumps([units[n] for n in meta.obs_names]),
        "obs_low": json.dumps(list(meta.obs_low)),
        "obs_high": json.dumps(list(meta.obs_high)),
        "action": meta.action,
        "action_scale_rad_per_unit": repr(float(meta.max_roll_step_rad)),
        "hidden_units": json.dumps(list(meta.hidden_units)),
        "policy_format": meta.format,
        "onnx_io": ONNX_IO,
        "tetherperch_version": __version__,
        "trained_with": json.dumps(meta.versions, sort_keys=True),
        "scenario_sha256": meta.scenario_sha256,
        "source": meta.source,
    }


def export_onnx(actor, path: str | Path, meta: PolicyMeta | None = None) -> Path:
    """Write the actor's deterministic action as an ONNX model at ``path``, with its
    metadata (:func:`onnx_metadata`).

    Args:
        actor: a ``SafeActor`` (``learn.weights.load_policy``) or a torch actor called
            ``actor(obs, deterministic=True)``.
        path: the ``.onnx`` file to write (atomically).
        meta: the policy's metadata; default ``actor.meta``.

    Raises:
        UserError: ``path`` cannot be written (missing folder, not a .onnx name).
    """
    import onnx
    import torch

    meta = meta if meta is not None else getattr(actor, "meta", None)
    if meta is None:
        raise ValueError("export_onnx: the actor has no .meta; pass meta=policy_meta(...)")
    path = Path(path)
    if path.suffix != ".onnx":
        raise UserError(f"--onnx {str(path)!r}: expected a file name ending in .onnx")
    if not path.parent.is_dir():
        raise UserError(f"--onnx {str(path)!r}: folder {str(path.parent)!r} does not exist")

    class Deterministic(torch.nn.Module):
        def __init__(self, actor) -> None:
            super().__init__()
            self.actor = actor

        def forward(self, obs):
            return self.actor(obs, deterministic=True)

    module = Deterministic(actor).eval()
    buf = io.BytesIO()
    with torch.no_grad():
        torch.onnx.export(
            module,
            (torch.zeros(1, 5),),
            # torch writes to a file object as well (its stub names paths only)
            buf,  # type: ignore[arg-type]
            input_names=["obs"],
            output_names=["action"],
            dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,  # torch.export cannot trace SB3 distributions (2.13)
        )
    model = onnx.load_model_from_string(buf.getvalue())
    model.doc_string = f"tetherperch flip actor (paper §III-B): {ONNX_IO}"
    for key, value in onnx_metadata(meta).items():
        model.metadata_props.add(key=key, value=value)
    try:
        write_bytes_atomic(path, model.SerializeToString())
    except OSError as exc:
        raise UserError(f"--onnx {str(path)!r}: cannot write ({exc.strerror})") from None
    return path


class _NotAPolicyError(Exception):
    """Why a file is not a flip policy graph (one UserError line)."""


def _check_graph(data: bytes) -> None:
    """An ONNX graph of standard operators with its weights inside (no external files)."""
    import onnx

    try:
        model = onnx.load_model_from_string(data)
    except Exception:  # protobuf's DecodeError and friends: not an ONNX model
        raise _NotAPolicyError("not an ONNX model") from None
    domains = {o.domain for o in model.opset_import} | {n.domain for n in model.graph.node}
    if not domains <= _STANDARD_DOMAINS:
        raise _NotAPolicyError(
            f"it uses operators of domain(s) {sorted(domains - _STANDARD_DOMAINS)}"
        )
    if any(t.data_location == onnx.TensorProto.EXTERNAL for t in model.graph.initializer):
        raise _NotAPolicyError("its weights point to external files")


class OnnxActor:
    """An exported flip actor run in onnxruntime: observations (N, 5) -> actions (N, 1)."""

    def __init__(self, session) -> None:
        self.session = session

    @classmethod
    def load(cls, path: str | Path, option: str = "--controller policy:PATH") -> OnnxActor:
        """Read and check an ONNX policy: bounded size, standard operators, obs -> action.

        Raises:
            UserError: anything else (one line).
        """
        import onnxruntime as ort

        try:
            if os.stat(path).st_size > MAX_ONNX_BYTES:
                raise _NotAPolicyError(f"it is over the {MAX_ONNX_BYTES} bytes a policy may be")
            data = Path(path).read_bytes()
            _check_graph(data)
            # from bytes, not the path: nothing beside the file is read
            sess = ort.InferenceSession(data, providers=["CPUExecutionProvider"])
            ins, outs = sess.get_inputs(), sess.get_outputs()
            if [i.name for i in ins] != ["obs"] or "action" not in [o.name for o in outs]:
                raise _NotAPolicyError("its inputs/outputs are not obs -> action")
            if ins[0].type != "tensor(float)" or len(ins[0].shape) != 2 or ins[0].shape[1] != 5:
                raise _NotAPolicyError(
                    f"its input is {ins[0].type} {ins[0].shape}; expected float (N, 5)"
                )
            actor = cls(sess)
            a = actor(np.zeros((2, 5), dtype=np.float32))
            if a.shape != (2, 1) or not np.all(np.abs(a) <= 1.0):
                raise _NotAPolicyError(
                    f"it maps (2, 5) to {a.shape}; expected actions (2, 1) in [-1, 1]"
                )
            return actor
        except _NotAPolicyError as exc:
            msg = str(exc)
        except OSError as exc:
            msg = f"cannot read it ({exc.strerror})"
        except Exception as exc:  # onnxruntime refuses malformed graphs in many ways
            msg = f"onnxruntime cannot run it ({exc.__class__.__name__})"
        raise UserError(
            f"{option} {str(path)!r}: {msg}; expected an ONNX flip policy (export-policy)"
        )

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (N, 1) for observations (N, 5)."""
        x = np.ascontiguousarray(np.asarray(obs, dtype=np.float32)[:, :5])
        return self.session.run(["action"], {"obs": x})[0]


def onnx_actions(path: str | Path, obs: np.ndarray) -> np.ndarray:
    """Run an exported policy in onnxruntime: actions (N, 1) for observations (N, 5)."""
    return OnnxActor.load(path, "--onnx")(obs)
