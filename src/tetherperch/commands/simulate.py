"""``tetherperch simulate``: the whole mission in the MuJoCo twin, N perturbed runs (§IV-V).

Each run flies the approach (hold, descend, the wind-up and throw, hover while the weight
wraps, round the branch to the flip start), then the flip with the chosen controller, the
disarm and the hang (twin/mission.py, docs/twin.md). Run i uses seed ``--seed + i``, which
draws its perturbation (start position, wind-up timing and acceleration, a wind gust,
motion-capture noise; ranges in ``[twin]``). Prints the success rate and the outcomes;
``--json`` gives ``success_rate``, ``outcomes``, ``mean_wraps``, ``mean_wrap_time_s``,
``real_time_factor`` and the runs; ``--out DIR`` writes ``missions.csv`` (one row per run)
and, of the first run, ``fig8_mission_path.png``, ``fig9_mission_attitude.png`` and
``mission.gif``; ``--record FILE.mcap`` writes the first run as ROS 2 messages in an MCAP
file (docs/recording.md); ``--viewer`` plays the first run in MuJoCo's viewer once it has
flown (a display needed). About 5 s of one core per run (20 s simulated, docs/twin.md).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import importlib.util
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tetherperch.approach.trajectory import SWINGS
from tetherperch.commands._output import add_common_output, out_dir, print_json, print_table
from tetherperch.config import ConfigError, Scenario
from tetherperch.errors import UserError
from tetherperch.guards import require_finite, require_hover
from tetherperch.io import atomic_path
from tetherperch.progress import rich_bar

if TYPE_CHECKING:  # the twin is imported in run(), when a command flies
    from tetherperch.twin.mission import MissionRun

MAX_RUNS = 10_000
MAX_JOBS = 64
FILES = {
    "runs_csv": "missions.csv",
    "fig8": "fig8_mission_path.png",
    "fig9": "fig9_mission_attitude.png",
    "animation": "mission.gif",
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``simulate``."""
    add_common_output(p)
    p.add_argument(
        "--controller",
        default="baseline",
        help="flip controller: baseline, policy (shipped) or policy:PATH (default: baseline)",
    )
    add_swing_argument(p)
    p.add_argument("--runs", type=int, default=1, help="perturbed missions (default: 1)")
    p.add_argument("--jobs", type=int, default=1, help="processes (default: 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run; run i uses seed + i")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_record_argument(p, "the first run (seed --seed)")
    p.add_argument(
        "--viewer",
        action="store_true",
        help="play the first run in MuJoCo's viewer once it has flown (needs a display)",
    )


def add_record_argument(p: argparse.ArgumentParser, what: str) -> None:
    """``--record FILE.mcap`` (``simulate``, ``flip`` and ``plan``)."""
    p.add_argument(
        "--record",
        metavar="FILE.mcap",
        help=f"write {what} as ROS 2 messages in an MCAP file for Foxglove, PlotJuggler or "
        "ros2 bag play (docs/recording.md; needs the ros extra)",
    )


def check_viewer() -> None:
    """UserError where MuJoCo's viewer cannot open: Linux without a display."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise UserError(
            "--viewer: no display here (DISPLAY and WAYLAND_DISPLAY are unset); expected a "
            "desktop session, or --record FILE.mcap to watch the run in Foxglove"
        )


def add_swing_argument(p: argparse.ArgumentParser) -> None:
    """``--swing``, the approach's swing (``simulate`` and ``plan``)."""
    p.add_argument(
        "--swing",
        default="figure8",
        help="the approach's swing: inplane (the paper's) or figure8 (§V-E) (default: figure8)",
    )


def check_swing(swing: str) -> None:
    """UserError unless ``swing`` is one of :data:`~tetherperch.approach.trajectory.SWINGS`."""
    if swing not in SWINGS:
        raise UserError(f"--swing {swing!r}: expected one of {', '.join(SWINGS)}")


def require_twin(command: str) -> None:
    """UserError when the twin extra (mujoco) is not installed."""
    if importlib.util.find_spec("mujoco") is None:
        raise UserError(
            f"{command}: needs mujoco; expected the twin extra (pip install 'tetherperch[twin]')"
        )


def _check(args: argparse.Namespace, sc: Scenario):
    """Every option before any work (UserError names the option)."""
    check_swing(args.swing)
    if args.viewer:
        check_viewer()
    if args.record is not None:
        from tetherperch.record.mcap_file import check_record_path

        check_record_path(args.record)
    if not 1 <= args.runs <= MAX_RUNS:
        raise UserError(f"--runs = {args.runs}: expected an integer in [1, {MAX_RUNS}]")
    if not 1 <= args.jobs <= MAX_JOBS:
        raise UserError(f"--jobs = {args.jobs}: expected an integer in [1, {MAX_JOBS}]")
    require_twin("simulate")
    require_hover(sc)  # the mission flies the drone and the kit (§V-C)
    from tetherperch.approach import plan_approach
    from tetherperch.flip.controllers import make_controller

    name = args.controller
    if name != "baseline" and name != "policy" and not name.startswith("policy:"):
        raise UserError(f"--controller {name!r}: expected baseline, policy or policy:PATH")
    try:
        controller = make_controller(name, sc)  # a bad policy file: UserError
    except ImportError as exc:
        raise UserError(
            f"--controller {name}: cannot load the policy (missing {exc.name or exc}); "
            "expected the learn extra (pip install 'tetherperch[learn]')"
        ) from None
    try:
        plan_approach(sc, args.swing)
    except ConfigError as exc:
        raise UserError(f"simulate: {exc}") from None
    return controller


class _Bar:
    """A rich progress bar over runs, on stderr; gone when the runs end (transient), so a
    check of the runs that fails after them (``require_stable``) is the only line left."""

    def __init__(self, total: int, label: str) -> None:
        self.bar = rich_bar(transient=True)
        self.task = self.bar.add_task(label, total=total)

    def __enter__(self) -> _Bar:
        self.bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bar.stop()

    def __call__(self, done: int, total: int) -> None:
        self.bar.update(self.task, completed=done)


def write_mission_outputs(
    out: Path, sc: Scenario, rows: list[dict], first: MissionRun, fmt: str = "png"
) -> dict[str, str]:
    """Write ``simulate --out``'s files: missions.csv and the first run's Fig. 8, Fig. 9
    (§V-D) and animation, each to a temporary name, all renamed once all are whole.

    Args:
        out: the output folder.
        sc: the Scenario the runs flew.
        rows: one row per run (the CSV's columns are the first row's keys).
        first: the first run, with its recorded series and frames.
        fmt: the figures' format, ``png``, ``pdf`` or ``svg`` (the animation is a GIF).

    Returns:
        The path of each file by its :data:`FILES` key, and ``animation_renderer``: the
        renderer the animation used (``mujoco`` or ``matplotlib``).
    """
    from tetherperch.commands._output import figure_file
    from tetherperch.report.mission_figures import (
        animate_mission,
        plot_mission_attitude,
        plot_mission_path,
    )

    names = {k: figure_file(v, fmt) if k in ("fig8", "fig9") else v for k, v in FILES.items()}
    # every file to a temporary name (io.atomic_path); all renamed only when all are whole
    with contextlib.ExitStack() as stack:
        tmp = {k: stack.enter_context(atomic_path(out / name)) for k, name in names.items()}
        with open(tmp["runs_csv"], "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        plot_mission_path(first, tmp["fig8"], sc.branch.radius_m)
        plot_mission_attitude(first, tmp["fig9"], sc.drone.max_thrust_n)
        _, used = animate_mission(sc, first, tmp["animation"])
    paths = {k: str(out / name) for k, name in names.items()}
    paths["animation_renderer"] = used
    return paths


def run(args: argparse.Namespace, sc: Scenario) -> int:
    """Fly the runs, print the summary (table or --json), write --out files."""
    _check(args, sc)
    out = out_dir(args.out)
    from tetherperch.twin.mission import (
        UNDEFINED_UNLESS_REACHED,
        mission_batch,
        require_stable,
        summarize_missions,
    )

    seeds = range(args.seed, args.seed + args.runs)
    kw: dict[str, Any] = {
        "controller": args.controller,
        "swing": args.swing,
        "jobs": args.jobs,
        "keep_first": out is not None or args.record is not None or args.viewer,
    }
    if args.no_progress or args.json:
        rows, first = mission_batch(sc, seeds, **kw)
    else:
        with _Bar(args.runs, f"twin missions ({args.swing})") as bar:
            rows, first = mission_batch(sc, seeds, progress=bar, **kw)
    require_stable(rows, sc, "simulate")
    summary = summarize_missions(rows)
    require_finite({**summary, "runs_detail": rows}, "simulate", sc,
                   allow_nan=UNDEFINED_UNLESS_REACHED)  # fmt: skip
    record = _recording(args, sc, first) if args.record is not None else None
    if args.viewer:
        assert first is not None  # kept: keep_first above
        play_in_viewer(sc, first)  # before the files: a viewer that fails leaves none
    paths: dict[str, str] = {}
    if out is not None:
        assert first is not None  # kept: keep_first above
        paths = write_mission_outputs(out, sc, rows, first, args.format)
    if record is not None:
        from tetherperch.io import write_bytes_atomic

        write_bytes_atomic(args.record, record)
        paths["record"] = args.record
    if args.json:
        print_json(
            {
                **summary,
                "controller": args.controller,
                "swing": args.swing,
                "seed": args.seed,
                "runs_detail": rows,
                "paths": paths,
            }
        )
        return 0
    counts = ", ".join(f"{k} {v}" for k, v in summary["outcomes"].items() if v) or "none"
    table = [
        ("runs", f"{summary['runs']}"),
        ("perched", f"{summary['success_rate']:.0%} (paper, real flights: 16/21 = 76 %)"),
        ("outcomes", counts),
        ("mean turns of the weight", f"{summary['mean_wraps']:.2f}"),
        ("mean rope wound on the branch", f"{summary['mean_wound_turns']:.2f} turns"),
        ("mean wrap time", _fmt(summary["mean_wrap_time_s"], "s")),
        ("real-time factor (one core per run)", f"{summary['real_time_factor']:.2f}"),
    ]
    print_table(f"Twin missions: {args.swing} swing, {args.controller} flip ({sc.name})", table)
    print(f"files: {out}" if out is not None else "no files written (use --out DIR)")
    if record is not None:
        print(f"recording: {args.record}")
    return 0


def _recording(args: argparse.Namespace, sc: Scenario, first) -> bytes:
    """The first run as an MCAP file's bytes (encoded before any file is written)."""
    from tetherperch.record.mcap_file import encode_mcap
    from tetherperch.record.sources import from_mission

    rec = from_mission(first, sc, controller=args.controller, scenario=sc.name)
    return encode_mcap(rec)


def play_in_viewer(sc: Scenario, run: MissionRun) -> None:
    """Play the run's frames (``twin.mission.FRAME_RATE_HZ``) in ``mujoco.viewer``'s passive
    window at the pace they were recorded, until the window is closed or the run ends.

    Args:
        sc: the Scenario the run flew (the viewer's model is built from it).
        run: the mission, with its recorded frames.

    Raises:
        UserError: the viewer did not open (no display with OpenGL; on macOS, not under
            mjpython).
    """
    import time

    import mujoco

    from tetherperch.twin.model import build_model

    tm = build_model(sc, drone_pos_m=tuple(run.series.pos_m[0]))
    data = mujoco.MjData(tm.model)
    try:
        import mujoco.viewer

        viewer = mujoco.viewer.launch_passive(tm.model, data)
    except Exception as exc:  # no GL for a window here, or macOS outside mjpython
        why = (str(exc).splitlines() or [""])[0]
        raise UserError(
            f"--viewer: MuJoCo's viewer did not open ({type(exc).__name__}: {why}); expected "
            "a display with OpenGL (on macOS, run under mjpython)"
        ) from None
    t0 = time.monotonic()
    with viewer:
        for t, q in zip(run.series.frame_t_s, run.series.frame_qpos, strict=True):
            if not viewer.is_running():
                break
            data.qpos[:] = q
            data.time = t
            mujoco.mj_forward(tm.model, data)
            viewer.sync()
            time.sleep(max(0.0, t - (time.monotonic() - t0)))


def _fmt(x: float, unit: str) -> str:
    import math

    return "n/a" if not math.isfinite(x) else f"{x:.2f} {unit}"


__all__ = [
    "FILES",
    "add_arguments",
    "add_record_argument",
    "add_swing_argument",
    "check_swing",
    "check_viewer",
    "play_in_viewer",
    "require_twin",
    "run",
    "write_mission_outputs",
]
