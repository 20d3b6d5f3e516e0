"""The ``tetherperch`` command: parsing, progress and output only; no physics here.

Each sub-command lives in ``tetherperch/commands/NAME.py`` with two functions:
``add_arguments(parser)`` and ``run(args, scenario) -> int``. Every sub-command takes the
Scenario options ``--preset``, ``--config`` and repeatable ``--set``; later ones override
earlier ones (preset < config file < --set, in the order given). Every command that writes
figures (:data:`FIGURE_COMMANDS`) also takes ``--format png|pdf|svg`` (default png).

Errors a user can cause (:class:`UserError`, :class:`~tetherperch.config.ConfigError`) print
one line on stderr and exit with code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
import threading
from collections.abc import Sequence

from tetherperch.config import ConfigError, did_you_mean, load_scenario
from tetherperch.errors import UserError

# name -> one-line help; the module tetherperch.commands.<name> ('-' read as '_') implements it.
COMMANDS: dict[str, str] = {
    "design": "tether length, wraps that hold, contact speed and angle, wrap time (Eq. 1-2)",
    "energy": "hover power, flight time with and without the kit, break-even perching",
    "flip": "evaluate a flip controller on the planar flip-over MDP (§III-B)",
    "train": (
        "learn the flip with SAC: the paper's reward curriculum, randomisation (§III-B); "
        "then an evolution strategy polishes a model that misses a target"
    ),
    "export-policy": "export the trained flip policy as ONNX for the flight computer",
    "convert-policy": "your own stable-baselines3 SAC .zip as a weights-only .safetensors policy",
    "compare-log": "a flown PX4 ULog: position with gaps, angles, thrust, battery (Fig. 8-10)",
    "plan": "one flight plan: approach, flip, disarm; CSV/JSON in ENU and PX4 NED/FRD",
    "simulate": "the whole mission in the MuJoCo twin: swing, wrap, flip, disarm, hang",
    "reproduce": "every paper figure the project can draw and report.md: claims, ours, why",
    "demo": "the whole story on the paper preset; tables and figures to tetherperch-out/",
    "sweep": "design points x seeds through design, energy, train, flip, twin; local or Ray",
    "config": "the resolved Scenario as TOML with units and bounds (show), the presets",
    "twin-model": "the MuJoCo twin's model as a readable MJCF file, to open in MuJoCo's viewer",
}


def _module(command: str):
    """The module that implements ``command``."""
    return importlib.import_module(f"tetherperch.commands.{command.replace('-', '_')}")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage error in one line with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message}{_choice_hint(message)}\n")
        raise SystemExit(2)


def _choice_hint(message: str) -> str:
    """For argparse's "invalid choice: 'X' (choose from 'A', 'B')": the choice nearest X."""
    found = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)$", message)
    if found is None:
        return ""
    return did_you_mean(found.group(1), re.findall(r"'([^']*)'", found.group(2)))


def _option_hint(parser: argparse.ArgumentParser, command: str, extra: list[str]) -> str:
    """The ``command``'s option nearest the first unrecognized ``--option`` in ``extra``."""
    words = [w.split("=", 1)[0] for w in extra if w.startswith("--")]
    # argparse shows a sub-parser's options only through its private _actions
    sub = next(
        a.choices[command] for a in parser._actions if isinstance(a, argparse._SubParsersAction)
    )
    options = [s for a in sub._actions for s in a.option_strings if s.startswith("--")]
    return did_you_mean(words[0], options) if words else ""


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


#: The commands that write figures; each takes ``--format``.
FIGURE_COMMANDS = frozenset(
    {
        "compare-log",
        "demo",
        "design",
        "energy",
        "flip",
        "plan",
        "reproduce",
        "simulate",
        "sweep",
        "train",
    }
)


def _figure_options(p: argparse.ArgumentParser) -> None:
    from tetherperch.io import FIGURE_FORMATS

    g = p.add_argument_group("figures")
    g.add_argument(
        "--format",
        default=FIGURE_FORMATS[0],
        choices=FIGURE_FORMATS,
        help=f"file format of the figures: {', '.join(FIGURE_FORMATS)} (default: png)",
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
        if name in FIGURE_COMMANDS:
            _figure_options(p)
        _module(name).add_arguments(p)
    return parser


def _out_folder(args: argparse.Namespace) -> tuple[str, str | None]:
    """(option, folder) of a command that holds its output folder's lock (:data:`LOCKED`);
    folder None: the run writes nothing."""
    if args.command == "train":
        from tetherperch.commands.train import DEFAULT_OUT

        return ("--resume", args.resume) if args.resume else ("--out", args.out or DEFAULT_OUT)
    if args.command == "sweep":
        from pathlib import Path

        from tetherperch.commands.sweep import DEFAULT_OUT

        return "--out", args.out or str(Path(DEFAULT_OUT) / Path(args.sweep_file).stem)
    return "--out", args.out


#: Commands that write runs into a folder: one process per folder (tetherperch.io.out_lock).
LOCKED = frozenset({"train", "sweep", "simulate", "reproduce", "demo"})


def _run(args: argparse.Namespace, scenario) -> int:
    """The command's ``run``, holding its output folder's lock where it has one."""
    from tetherperch.commands._output import check_seed

    if args.command != "sweep" and isinstance(getattr(args, "seed", None), int):
        check_seed(args.seed)
    from tetherperch.io import out_lock, removed_if_failed

    run = _module(args.command).run
    option, folder = _out_folder(args) if args.command in LOCKED else ("--out", None)
    if folder is None:
        with removed_if_failed(getattr(args, "out", None)):  # an error leaves no empty folder
            return int(run(args, scenario) or 0)
    with out_lock(folder, option):
        return int(run(args, scenario) or 0)


def _one_line(text: str) -> str:
    """``text`` with control characters (newlines, escape codes) shown as Python escapes."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _interrupt(signum: int, frame: object) -> None:
    """SIGTERM as Ctrl-C: ``kill`` or a batch scheduler's stop then saves a training's
    checkpoint and stops a sweep's workers, where the default action would orphan them."""
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``tetherperch`` console script; returns the exit code."""
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:  # parse_args' own error, with the command's nearest option
        parser.error(
            f"unrecognized arguments: {' '.join(extra)}{_option_hint(parser, args.command, extra)}"
        )
    main_thread = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGTERM, _interrupt) if main_thread else None
    try:
        scenario = load_scenario(args.preset, args.config, args.sets)
        return _run(args, scenario)
    except (ConfigError, UserError) as exc:
        sys.stderr.write(f"tetherperch {args.command}: error: {_one_line(str(exc))}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"tetherperch {args.command}: interrupted\n")
        return 130
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, signal.SIG_DFL if before is None else before)


if __name__ == "__main__":
    raise SystemExit(main())
