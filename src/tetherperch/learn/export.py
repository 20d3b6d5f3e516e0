"""Export a trained actor as ONNX for an onboard computer (the paper flew a Raspberry Pi 4).

The graph maps observations ``obs`` (batch, 5) float32 — (y, z, roll, vy, vz) as in
``flip.env`` — to the deterministic action ``action`` (batch, 1) in [-1, 1]: the roll
set-point change divided by ``flip.max_roll_step_rad``.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from tetherperch.errors import UserError
from tetherperch.io import atomic_path

__all__ = ["MAX_ONNX_BYTES", "OnnxActor", "export_onnx", "onnx_actions"]

OPSET = 17
MAX_ONNX_BYTES = 64 * 2**20  # the flip actor exports to ~0.3 MB; this bounds what is read
_STANDARD_DOMAINS = {"", "ai.onnx"}  # no custom operators: they would load native code


def export_onnx(actor, path: str | Path) -> Path:
    """Write the actor's deterministic action as an ONNX model at ``path``.

    Raises:
        UserError: ``path`` cannot be written (missing folder, not a .onnx name).
    """
    import torch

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
    try:
        with atomic_path(path) as tmp, torch.no_grad():
            torch.onnx.export(
                module,
                (torch.zeros(1, 5),),
                str(tmp),
                input_names=["obs"],
                output_names=["action"],
                dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
                opset_version=OPSET,
                dynamo=False,  # torch.export cannot trace SB3 distributions (2.13)
            )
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
