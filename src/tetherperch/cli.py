"""The ``tetherperch`` command: parsing, progress and output only; no physics here.

Each sub-command lives in ``tetherperch/commands/NAME.py`` with two functions:
``add_arguments(parser)`` and ``run(args, scenario) -> int``. Every sub-command takes the
Scenario options ``--preset``, ``--config`` and repeatable ``--set``; later ones override
earlier ones (preset < config file < --set, in the order given).

Errors a user can cause (:class:`UserError`, :class:`~tetherperch.config.ConfigError`) print
one line on stderr and exit with code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from tetherperch.config import ConfigError, load_scenario
from tetherperch.errors import UserError

# name -> one-line help; the module tetherperch.commands.<name> ('-' read as '_') implements it.
COMMANDS: dict[str, str] = {
    "design": "tether length, wraps that hold, contact speed and angle, wrap time (Eq. 1-2)",
    "energy": "hover power, flight time with and without the kit, break-even perching",
    "flip": "evaluate a flip controller on the planar flip-over MDP (§III-B)",
    "train": "learn the flip with SAC: the paper's reward curriculum, randomisation (§III-B)",
    "export-policy": "export the trained flip policy as ONNX for the flight computer",
    "compare-log": "a flown PX4 ULog: position with gaps, angles, thrust, battery (Fig. 8-10)",
    "plan": "one flight plan: approach, flip, disarm; CSV/JSON in ENU and PX4 NED/FRD",
    "simulate": "the whole mission in the MuJoCo twin: swing, wrap, flip, disarm, hang",
    "reproduce": "every paper figure the project can draw and report.md: claims, ours, why",
    "demo": "the whole story on the paper preset; tables and figures to tetherperch-out/",
    "sweep": "design points x seeds through design, energy, train, flip, twin; local or Ray",
}


def _module(command: str):
    """The module that implements ``command``."""
    return importlib.import_module(f"tetherperch.commands.{command.replace('-', '_')}")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _scenario_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--preset", default="paper", help="preset name (default: paper)")
    g.add_argument("--config", metavar="FILE.toml", help="TOML file overriding the preset")
    g.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one value; repeatable; applied after --config",
    )


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every sub-command (imports each command module)."""
    parser = _Parser(
        prog="tetherperch",
        description="Design, plan, learn and check tethered perching of drones on tree "
        "branches (after Hauf et al., 'Learning Tethered Perching for Aerial Robots').",
    )
    from tetherperch import __version__

    parser.add_argument("--version", action="version", version=f"tetherperch {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, help_ in COMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_)
        _scenario_options(p)
        _module(name).add_arguments(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tetherperch`` console script; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        scenario = load_scenario(args.preset, args.config, args.sets)
        return int(_module(args.command).run(args, scenario) or 0)
    except (ConfigError, UserError) as exc:
        sys.stderr.write(f"tetherperch {args.command}: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"tetherperch {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
