"""``tetherperch convert-policy``: one's own stable-baselines3 SAC zip as a weights-only policy.

An SB3 zip can run code when opened (docs/security.md), so every other command refuses it;
this one reads it because its user says, with ``--trust-this-file``, that they made it.
"""

from __future__ import annotations

import argparse

from tetherperch.commands._output import print_json, print_table
from tetherperch.config import Scenario
from tetherperch.errors import UserError


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``convert-policy``."""
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--zip", metavar="FILE.zip", required=True, help="SB3 SAC zip to convert")
    p.add_argument("--out", metavar="FILE.safetensors", required=True, help="policy file to write")
    p.add_argument(
        "--trust-this-file",
        action="store_true",
        help="you made the zip yourself: its policy.pth is read with torch's weights-only "
        "unpickler (never its pickled 'data')",
    )


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Convert, then check the new file flies as the zip's actor did."""
    from pathlib import Path

    if not args.trust_this_file:
        raise UserError(
            f"--zip {args.zip!r}: a zip is pickle underneath; convert only a zip you made "
            f"yourself, and say so with --trust-this-file"
        )
    out = Path(args.out)
    if out.suffix != ".safetensors":
        raise UserError(f"--out {args.out!r}: expected a file name ending in .safetensors")
    if not out.parent.is_dir():
        raise UserError(f"--out {args.out!r}: its folder does not exist; expected a folder")
    import torch

    from tetherperch.learn.convert import sb3_zip_actor
    from tetherperch.learn.weights import load_policy, policy_meta, save_policy

    tensors, hidden = sb3_zip_actor(args.zip)
    meta = policy_meta(sc, hidden, source=f"converted from {Path(args.zip).name}")
    try:
        save_policy(tensors, meta, out)
    except ValueError as exc:  # the zip's actor is not the flip's
        raise UserError(f"--zip {args.zip!r}: {exc}; expected a flip SAC actor") from None
    back = load_policy(out, "--out").tensors()
    assert all(torch.equal(back[k], tensors[k]) for k in tensors), "read back differs"
    info = {
        "policy": str(out),
        "hidden_units": list(hidden),
        "scenario_sha256": meta.scenario_sha256,
    }
    if args.json:
        print_json(info)
    else:
        print_table("Policy converted (weights only)", [(k, str(v)) for k, v in info.items()])
    return 0
