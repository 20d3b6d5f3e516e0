"""``tetherperch twin-model``: the MuJoCo twin's model as a readable MJCF file.

The file is the twin's own ``MjSpec`` (twin/model.py: drone, rope, sensor weight, branch,
rotor actuators) written by MuJoCo's XML writer, one element per line, indented, with the
inertia of every body it compiled. It adds one keyframe, ``start``: the state a ``simulate``
mission of this ``--swing`` starts from (the drone at rest at the plan's first point, the
rope hanging straight down), so ``python -m mujoco.viewer --mjcf=twin.xml`` can show it.
The twin never reads this file: it compiles the spec itself. docs/twin.md.
"""

from __future__ import annotations

import argparse

from tetherperch.commands._output import print_json, print_table
from tetherperch.commands.config import write_out_file
from tetherperch.commands.simulate import add_swing_argument, check_swing, require_twin
from tetherperch.config import ConfigError, Scenario
from tetherperch.errors import UserError
from tetherperch.io import check_out_file

__all__ = ["START_KEY", "add_arguments", "run", "twin_mjcf"]

#: Name of the keyframe that holds the mission's start state.
START_KEY = "start"


def twin_mjcf(sc: Scenario, swing: str = "figure8") -> str:
    """The twin's MJCF for ``sc`` with the keyframe :data:`START_KEY` of a ``swing``
    mission's nominal start (twin/mission.py places the drone there before it flies).

    Raises:
        ConfigError: a Scenario the twin cannot build, or whose approach cannot be planned.
    """
    import numpy as np

    from tetherperch.approach import plan_approach
    from tetherperch.twin.model import build_model, build_spec
    from tetherperch.twin.sim import TwinSim

    sim = TwinSim(sc, build_model(sc))  # the twin's own model (its refusals: ConfigError)
    sim.place(plan_approach(sc, swing).pos_m[0])  # seconds: the wind-up is planned
    spec = build_spec(sc)
    spec.add_key(name=START_KEY, time=0.0, qpos=sim.d.qpos.copy(), qvel=np.zeros(sim.m.nv))
    spec.compile()  # the writer needs the compiled inertias (compiler.saveinertial)
    return spec.to_xml()


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``twin-model``."""
    p.add_argument("--out", metavar="FILE.xml", required=True, help="MJCF file to write (.xml)")
    add_swing_argument(p)
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Build the twin, write its MJCF, and report what the file holds (read back by MuJoCo)."""
    check_swing(args.swing)
    check_out_file(args.out, ".xml")
    require_twin("twin-model")
    try:
        text = twin_mjcf(sc, args.swing)
    except ConfigError as exc:
        raise UserError(f"twin-model: {exc}") from None
    path = write_out_file(args.out, text, ".xml")
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(path))
    info = {
        "mjcf": str(path),
        "lines": len(text.splitlines()),
        "swing": args.swing,
        "nq": m.nq,
        "nv": m.nv,
        "nbody": m.nbody,
        "ngeom": m.ngeom,
        "neq": m.neq,
        "nu": m.nu,
        "nkey": m.nkey,
        "total_mass_kg": float(m.body_mass.sum()),
    }
    if args.json:
        print_json(info)
    else:
        print_table(
            f"Twin model written as MJCF ({sc.name})", [(k, str(v)) for k, v in info.items()]
        )
    return 0
