"""``tetherperch export-policy``: the trained actor as ONNX for the flight computer."""

from __future__ import annotations

import argparse

from tetherperch.commands._output import print_json, print_table
from tetherperch.config import Scenario
from tetherperch.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``export-policy``."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--onnx", metavar="FILE", required=True, help="ONNX file to write (.onnx)")
    p.add_argument(
        "--policy",
        metavar="PATH",
        help="policy .safetensors or train output folder (default: the shipped policy)",
    )


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Export, then check the ONNX actions against torch on a batch of observations."""
    from pathlib import Path

    if Path(args.onnx).suffix != ".onnx":
        raise UserError(f"--onnx {args.onnx!r}: expected a file name ending in .onnx")
    if not Path(args.onnx).parent.is_dir():
        raise UserError(f"--onnx {args.onnx!r}: its folder does not exist; expected a folder")
    import numpy as np

    from tetherperch.flip.env import OBS_DIM
    from tetherperch.learn.export import export_onnx, onnx_actions
    from tetherperch.learn.policy import PolicyController, load_actor, resolve_policy_path

    if resolve_policy_path(args.policy, "--policy").suffix == ".onnx":
        raise UserError(f"--policy {args.policy!r}: is ONNX already; expected a .safetensors")
    actor = load_actor(args.policy, option="--policy")
    path = export_onnx(actor, args.onnx)
    rng = np.random.default_rng(0)
    # over the observation's bounds, as stored with the policy
    lo, hi = np.array(actor.meta.obs_low), np.array(actor.meta.obs_high)
    obs = rng.uniform(lo, hi, size=(256, OBS_DIM)).astype(np.float32)
    diff = float(np.max(np.abs(onnx_actions(path, obs) - PolicyController(actor)(obs))))
    info = {
        "onnx": str(path),
        "inputs": "obs (N, 5) float32",
        "outputs": "action (N, 1)",
        "max_abs_diff_vs_torch": diff,
    }
    if args.json:
        print_json(info)
    else:
        print_table("Policy exported as ONNX", [(k, str(v)) for k, v in info.items()])
    return 0
