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
        help="policy .zip or train output folder (default: the shipped policy)",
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
    from tetherperch.learn.policy import PolicyController, load_sac

    model = load_sac(args.policy, option="--policy")
    path = export_onnx(model.policy.actor, args.onnx)
    rng = np.random.default_rng(0)
    # the actor's input: the observation's numbers (the critic's state, if any, follows them)
    lo, hi = model.observation_space.low[:OBS_DIM], model.observation_space.high[:OBS_DIM]
    obs = rng.uniform(lo, hi, size=(256, OBS_DIM)).astype(np.float32)
    diff = float(
        np.max(np.abs(onnx_actions(path, obs) - PolicyController(model.policy.actor)(obs)))
    )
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
