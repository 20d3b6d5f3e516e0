"""The MuJoCo twin's speed: real-time factor at N = 20, 40, 80 and perch runs per minute.

Run: ``.venv/bin/python benchmarks/twin.py`` (``--help`` for options; ``--json``).

Rows, all on one core unless said (simulated seconds per wall second = real-time factor):
- reference: the drone alone (``build_model(sc, rope=False)``) hovering under the SE(3)
  controller, measured in the same run; every other row is also given as a ratio to it;
- drone + hanging chain (no contacts) at N = 20, 40, 80, hover;
- the perch phases (twin/perch.py: wound start, baseline flip, disarm, hang) at N = 20, 40:
  rope on the branch, noslip, contacts; the mission's costliest part;
- perch runs per minute with ``--jobs 1`` and ``--jobs 2`` (N = 40, baseline, seeds 0..);
- whole missions (twin/mission.py: approach, wind-up, wrap, the way round, flip, hang;
  figure-of-eight swing, baseline) per minute with ``--jobs 1`` and ``--jobs 2``, and their
  real-time factor (``--mission-runs``; 0 leaves them out).

The twin's step is ``twin.timestep_s`` (0.5 ms) for every row.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from tetherperch.config import Scenario, load_scenario


def hover_rtf(sc: Scenario, rope: bool, sim_s: float) -> float:
    """Simulated seconds per wall second of a hover (controller at ``control.rate_hz``)."""
    import mujoco

    from tetherperch.twin.control import Setpoint, control_params, position_control
    from tetherperch.twin.model import build_model
    from tetherperch.twin.perch import drone_state

    tm = build_model(sc, rope=rope)
    m = tm.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    carried = sc.tether.kit_mass_kg if rope else 0.0
    params = control_params(sc, carried_mass_kg=carried)
    sp = Setpoint(d.qpos[tm.free_qpos : tm.free_qpos + 3].copy(), np.zeros(3), np.zeros(3))
    every = max(1, round(1.0 / (sc.control.rate_hz * m.opt.timestep)))
    n = round(sim_s / m.opt.timestep)
    t0 = time.perf_counter()
    for i in range(n):
        if i % every == 0:
            d.ctrl[:] = position_control(params, drone_state(tm, d), sp)[0]
        mujoco.mj_step(m, d)
    return sim_s / (time.perf_counter() - t0)


def perch_rtf(sc: Scenario) -> tuple[float, str]:
    """Real-time factor of one baseline perch run, and its outcome."""
    from tetherperch.twin.perch import perch_batch

    row = perch_batch(sc, [0])[0]
    return row["simulated_s"] / row["wall_s"], row["outcome"]


def runs_per_minute(sc: Scenario, runs: int, jobs: int) -> tuple[float, list[str]]:
    """Perch runs per wall minute with ``jobs`` processes (process start-up included)."""
    from tetherperch.twin.perch import perch_batch

    t0 = time.perf_counter()
    rows = perch_batch(sc, list(range(runs)), jobs=jobs)
    return 60.0 * runs / (time.perf_counter() - t0), [r["outcome"] for r in rows]


def missions_per_minute(sc: Scenario, runs: int, jobs: int) -> tuple[float, float, list[str]]:
    """Whole missions per wall minute with ``jobs`` processes, their real-time factor (one
    core per run) and outcomes."""
    from tetherperch.twin.mission import mission_batch, summarize_missions

    t0 = time.perf_counter()
    rows, _ = mission_batch(sc, range(runs), swing="figure8", jobs=jobs)
    wall = time.perf_counter() - t0
    rtf = summarize_missions(rows)["real_time_factor"]
    return 60.0 * runs / wall, rtf, [r["outcome"] for r in rows]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hover-s", type=float, default=2.0, help="simulated hover per row [s]")
    ap.add_argument("--runs", type=int, default=4, help="perch runs per --jobs row")
    ap.add_argument("--mission-runs", type=int, default=2, help="missions per --jobs row")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    base = load_scenario("paper")
    out: dict = {"machine": platform.processor() or platform.machine()}
    ref = hover_rtf(base, rope=False, sim_s=args.hover_s)
    out["reference_drone_alone_rtf"] = ref
    for n in (20, 40, 80):
        sc = base.with_values(twin={"segments": n})
        out[f"hover_chain_n{n}_rtf"] = hover_rtf(sc, rope=True, sim_s=args.hover_s)
    for n in (20, 40):
        sc = base.with_values(twin={"segments": n})
        rtf, outcome = perch_rtf(sc)
        out[f"perch_n{n}_rtf"], out[f"perch_n{n}_outcome"] = rtf, outcome
    for jobs in (1, 2):
        rpm, outcomes = runs_per_minute(base, args.runs, jobs)
        out[f"perch_runs_per_min_jobs{jobs}"] = rpm
        out[f"perch_outcomes_jobs{jobs}"] = outcomes
    for jobs in (1, 2) if args.mission_runs else ():
        rpm, rtf, outcomes = missions_per_minute(base, args.mission_runs, jobs)
        out[f"mission_runs_per_min_jobs{jobs}"] = rpm
        out[f"mission_jobs{jobs}_rtf"] = rtf
        out[f"mission_outcomes_jobs{jobs}"] = outcomes
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{'row':<34} {'real-time factor':>16} {'x reference':>12}")
    for key, value in out.items():
        if key.endswith("_rtf"):
            print(f"{key:<34} {value:>16.3f} {value / ref:>12.4f}")
    for jobs in (1, 2):
        print(f"perch runs/min, --jobs {jobs}: {out[f'perch_runs_per_min_jobs{jobs}']:.2f}")
        if f"mission_runs_per_min_jobs{jobs}" in out:
            rpm = out[f"mission_runs_per_min_jobs{jobs}"]
            print(f"missions/min, --jobs {jobs}: {rpm:.2f} {out[f'mission_outcomes_jobs{jobs}']}")
    print(
        "outcomes:", out["perch_n20_outcome"], out["perch_n40_outcome"], out["perch_outcomes_jobs2"]
    )


if __name__ == "__main__":
    main()
