"""The MuJoCo twin's speed: whole missions, old rope and new side by side, against a reference.

Run: ``.venv/bin/python benchmarks/twin.py`` (``--help`` for options; ``--json``).

Rows, each on one core, as real-time factors (simulated seconds per wall second) and as
ratios to the reference measured in the same run:

- reference: the drone alone (``build_model(sc, rope=False)``) hovering under the SE(3)
  controller at ``control.rate_hz``, MuJoCo stepping at ``twin.timestep_s``;
- the rope hanging under a hovering drone (no contacts), for ``twin.rope_model = chain``
  (one serial chain, the model before) and ``subchains`` (the default);
- whole missions of the paper preset (figure-of-eight, baseline flip, seeds 0..): the
  Scenario's defaults, and the previous twin's rope and numerics (the serial chain of 40
  equal capsules at one 0.5 ms step, 1 ms contacts, noslip 10, impratio 1), flown by the same
  mission code; for the defaults also the time per phase and the physics' share of it.

The processes' first mission plans the wind-up (about a second, cached after); it is flown
before the timed ones and not counted.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

from tetherperch.config import Scenario, load_scenario

#: The twin before the sub-chains (the previous defaults), as Scenario overrides.
PREVIOUS_TWIN = {
    "rope_model": "chain",
    "segments": 40,
    "segment_taper": 1.0,
    "timestep_s": 0.0005,
    "coarse_timestep_s": 0.0005,
    "impact_timestep_s": 0.0005,
    "contact_timeconst_s": 0.001,
    "noslip_iterations": 10,
    "impratio": 1.0,
}


def hover_rtf(sc: Scenario, rope: bool, sim_s: float, dt_s: float) -> float:
    """Simulated seconds per wall second of a hover at step ``dt_s``."""
    from tetherperch.twin.control import control_params, position_thrusts
    from tetherperch.twin.model import build_model
    from tetherperch.twin.sim import TwinSim

    sim = TwinSim(sc, build_model(sc, rope=rope))
    start = np.array([0.0, -2.5, 2.0])
    sim.place(start)
    sim.set_timestep(dt_s)
    params = control_params(sc, carried_mass_kg=sc.tether.kit_mass_kg if rope else 0.0)
    per_tick = max(1, round(1.0 / (sc.control.rate_hz * dt_s)))
    still = [0.0, 0.0, 0.0]
    sp = start.tolist()
    t0 = time.perf_counter()
    for _ in range(round(sim_s * sc.control.rate_hz)):
        pos, vel, rot, omega = sim.drone()
        u, _ = position_thrusts(params, pos, vel, rot, omega, sp, still, still)
        sim.set_thrusts(u)
        sim.step(per_tick)
    return sim_s / (time.perf_counter() - t0)


def mission_rates(sc: Scenario, seeds: list[int]) -> dict:
    """Whole missions flown one after another in this process: their real-time factor
    (total simulated / total wall), outcomes, and per phase the simulated time, the wall
    time and MuJoCo's own step time (``mjData.timer``)."""
    import mujoco

    from tetherperch.flip.baseline import BaselineController
    from tetherperch.twin import mission, phases

    phase_fns = ("fly_approach", "fly_to_flip", "fly_flip", "hang")
    totals = {name: np.zeros(3) for name in phase_fns}

    def timed(name: str, fn):
        def run(f, *args, **kwargs):
            d, i = f.sim.d, int(mujoco.mjtTimer.mjTIMER_STEP)
            t_sim, t_phys, t_wall = d.time, d.timer[i].duration, time.perf_counter()
            out = fn(f, *args, **kwargs)
            totals[name] += [
                d.time - t_sim,
                time.perf_counter() - t_wall,
                d.timer[i].duration - t_phys,
            ]
            return out

        return run

    controller = BaselineController.from_scenario(sc)
    mission.mission_run(sc, controller, swing="figure8", seed=10_000, frames=False)  # warm-up
    saved = {n: getattr(mission, n) for n in phase_fns}
    for n in phase_fns:
        setattr(mission, n, timed(n, getattr(phases, n)))
    try:
        runs = [
            mission.mission_run(sc, controller, swing="figure8", seed=s, frames=False)
            for s in seeds
        ]
    finally:
        for n, fn in saved.items():
            setattr(mission, n, fn)
    sim_s = sum(r.sim_s for r in runs)
    wall_s = sum(r.wall_s for r in runs)
    return {
        "runs": len(runs),
        "rtf": sim_s / wall_s,
        "wall_s_per_mission": wall_s / len(runs),
        "sim_s_per_mission": sim_s / len(runs),
        "outcomes": [str(r.outcome) for r in runs],
        "phases": {
            n.removeprefix("fly_"): {
                "sim_s": v[0] / len(runs),
                "wall_s": v[1] / len(runs),
                "physics_s": v[2] / len(runs),
                "rtf": v[0] / v[1] if v[1] else float("nan"),
            }
            for n, v in totals.items()
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hover-s", type=float, default=4.0, help="simulated hover per row [s]")
    ap.add_argument("--runs", type=int, default=3, help="missions at the defaults")
    ap.add_argument("--old-runs", type=int, default=1, help="missions of the previous twin")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    sc = load_scenario("paper")
    old = sc.with_values(twin=PREVIOUS_TWIN)
    tw = sc.twin
    out: dict = {"machine": platform.processor() or platform.machine(), "date": time.ctime()}
    ref = hover_rtf(sc, rope=False, sim_s=args.hover_s, dt_s=tw.timestep_s)
    out["reference_drone_alone_rtf"] = ref
    out["hover_subchains_coarse_step_rtf"] = hover_rtf(sc, True, args.hover_s, tw.coarse_timestep_s)
    out["hover_subchains_rtf"] = hover_rtf(sc, True, args.hover_s, tw.timestep_s)
    out["hover_previous_chain_rtf"] = hover_rtf(old, True, args.hover_s, old.twin.timestep_s)
    out["mission"] = mission_rates(sc, list(range(args.runs)))
    out["mission_rtf"] = out["mission"]["rtf"]
    if args.old_runs:
        out["previous"] = mission_rates(old, list(range(args.old_runs)))
        out["mission_previous_twin_rtf"] = out["previous"]["rtf"]
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{'row':<34} {'real-time factor':>16} {'x reference':>12}")
    for key, value in out.items():
        if key.endswith("_rtf"):
            print(f"{key:<34} {value:>16.3f} {value / ref:>12.4f}")
    for label, res in (("defaults", out["mission"]), ("previous twin", out.get("previous"))):
        if res is None:
            continue
        print(f"\nwhole missions, {label}: {res['runs']} runs, outcomes {res['outcomes']}")
        for name, p in res["phases"].items():
            print(
                f"  {name:10s} {p['sim_s']:6.2f} s simulated, {p['wall_s']:5.2f} s wall "
                f"({p['physics_s']:5.2f} s in mj_step): {p['rtf']:5.2f}x"
            )


if __name__ == "__main__":
    main()
