"""Why the twin's rope slips in the flip where the flip MDP perches (issue 17, part 3).

Flies whole twin missions (twin/mission.py's plan, perturbation and phases, the baseline or
the shipped policy) and, at every control tick of the flip (2 ms) and of the hang's first
0.5 s, reads off the rope on the branch:

- the rope's tension at every node, from MuJoCo's constraint forces: a ball joint's
  reaction (``cfrc_int`` after ``mj_rnePostConstraint``) and a sub-chain junction's connect
  force (``efc_force``), projected on the capsule's axis;
- the capsules pressed on the branch (rope-branch contacts with a normal force): the first
  and the last from the drone's end, and ``phi``, the angle the rope's direction turns from
  the capsule before the first to the capsule after the last (the wrap angle the capstan
  integrates over; the polar span of the contact points is kept too);
- ``T_drone``, the tension where the rope meets the branch on the drone's side (the top of
  the first pressed capsule), ``T_weight`` where it leaves towards the weight (the bottom of
  the last), their ratio against Euler-Eytelwein's exp(mu phi) (mu =
  ``tether.friction_coefficient``);
- the slide of the wound rope round the branch (the slip test's probe, twin/phases.py), the
  weight's speed and how many rope-on-rope contacts lie between the first and last pressed
  capsule.

The MDP flies the same controller from each seed's twin flip start (twin/agreement.py's
rule); its peak 20 ms mean tension and its capstan limit are printed beside the twin's.

Slip onset: the first tick at which the probe's slide exceeds ``--onset-mm`` (default 5 mm)
above its value at the flip start. For seeds that did not slip, the row is taken at the tick
of the highest capstan use T_drone / (T_weight exp(mu phi)). Single ticks are noisy (the
tensions ring at a few ms), so the row also averages the ticks at which the rope slides
(the probe's slide rate above ``SLIDING_MPS``): mean T_drone / mean T_weight against
exp(mu mean phi), and the friction coefficient that ratio implies, ln(ratio) / phi.

Run (about 10 s a seed on one core; one process)::

    .venv/bin/python benchmarks/flip_slip_study.py                 # the study's 20 seeds
    .venv/bin/python benchmarks/flip_slip_study.py --seeds 35 57 --json
    .venv/bin/python benchmarks/flip_slip_study.py --set tether.friction_coefficient=0.4

Prints one markdown table, a row per seed: seed, outcome (twin / MDP), wound turns at the
end of the wrap hover, phi in contact at the flip start and at the row's tick [turns],
T_drone peak over the flip (per tick and as the MDP's 20 ms mean), T_drone and T_weight at
the row's tick, their ratio, exp(mu phi), the weight's peak speed and free end, the sliding
ticks' mean ratio / exp(mu phi) and implied mu, the MDP's peak (20 ms) tension, and
m_w g exp(mu phi) at the seed's wound turns. ``--json`` prints the rows (and per-seed
summaries of the flip's series) as one JSON object instead. ``--series DIR`` writes each
seed's series as ``DIR/seed_<n>.csv``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tetherperch.config import ConfigError, Scenario, load_scenario
from tetherperch.twin.studies import rope_node_tensions

#: The study's seeds (paper preset, figure-of-eight, baseline, mujoco 4.0.1): the 10 that slip
#: in the twin where the MDP perches, and the 10 perched ones with the fewest turns wound of
#: seeds 0-219 (2.84-2.88 turns; every slip wound 2.04-2.33).
SLIPPED = (35, 57, 89, 92, 104, 109, 151, 152, 173, 217)
PERCHED_FEWEST = (133, 74, 9, 21, 150, 166, 184, 176, 188, 99)
DEFAULT_SEEDS = SLIPPED + PERCHED_FEWEST

#: The wound rope slides (the probe's slide rate above this) [m/s]: the ticks whose tensions
#: the sliding columns average.
SLIDING_MPS = 0.05

#: Sample columns of the per-tick series.
COLUMNS = (
    "t_s",
    "slid_m",
    "phi_rad",
    "polar_span_rad",
    "first",
    "last",
    "t_drone_n",
    "t_weight_n",
    "t_tether_point_n",
    "weight_speed_mps",
    "weight_free_m",
    "rope_rope",
    "branch_normal_n",
)


# ---------------------------------------------------------------------------- the measures


def branch_contacts(sim) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Capsules pressed on the branch now: (indices (K,), their contact points' polar angles
    (K,)), rope-on-rope contacts with a normal force (pairs (J, 2)), and the summed normal
    force on the branch [N]."""
    import mujoco

    m, d, tm = sim.m, sim.d, sim.tm
    seg = np.full(m.ngeom, -1)
    seg[tm.segment_geoms] = np.arange(len(tm.segment_geoms))
    caps, angles, pairs, normal = [], [], [], 0.0
    f6 = np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        if c.efc_address < 0:
            continue
        g1, g2 = int(c.geom[0]), int(c.geom[1])
        mujoco.mj_contactForce(m, d, i, f6)
        if f6[0] <= 0.0:
            continue
        if tm.branch_geom in (g1, g2):
            other = g2 if g1 == tm.branch_geom else g1
            if seg[other] >= 0:
                caps.append(int(seg[other]))
                angles.append(math.atan2(c.pos[2], c.pos[1]))
                normal += float(f6[0])
        elif seg[g1] >= 0 and seg[g2] >= 0:
            pairs.append((int(seg[g1]), int(seg[g2])))
    order = np.argsort(caps)
    return (
        np.asarray(caps, dtype=int)[order],
        np.asarray(angles)[order],
        np.asarray(pairs, dtype=int).reshape(-1, 2),
        normal,
    )


def turning_rad(ends: np.ndarray, i: int, j: int) -> float:
    """How far the rope's direction (projected on the y-z plane) turns from capsule i to
    capsule j, unwrapped, unsigned [rad]."""
    d = np.diff(ends[i : j + 2, 1:], axis=0)
    a = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return float(abs(a[-1] - a[0]))


@dataclass
class Series:
    """The flip's per-tick samples (COLUMNS)."""

    rows: list[tuple] = field(default_factory=list)

    def array(self) -> dict[str, np.ndarray]:
        a = np.array(self.rows, dtype=float).reshape(-1, len(COLUMNS))
        return {k: a[:, i] for i, k in enumerate(COLUMNS)}


def sample(sim, probe_slid_m: float, t0_s: float) -> tuple[tuple, np.ndarray]:
    """One row of the series (COLUMNS) and the weight's position."""
    import mujoco

    ends = sim.rope_ends()
    n = len(ends) - 1
    tens = rope_node_tensions(sim)
    caps, angles, pairs, normal = branch_contacts(sim)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(sim.m, sim.d, mujoco.mjtObj.mjOBJ_BODY, sim.tm.weight_body, vel, 0)
    w_speed = float(np.linalg.norm(vel[3:]))
    if caps.size:
        first, last = int(caps[0]), int(caps[-1])
        phi = turning_rad(ends, max(first - 1, 0), min(last + 1, n - 1))
        span = float(abs(np.unwrap(angles)[-1] - np.unwrap(angles)[0]))
        t_d, t_w = float(tens[first]), float(tens[last + 1])
        inside = (
            pairs[(pairs.min(axis=1) >= first) & (pairs.max(axis=1) <= last)]
            if len(pairs)
            else pairs
        )
        lengths = sim.tm.segment_lengths_m
        w_free = float(np.sum(lengths[last + 1 :]) + 0.5 * lengths[last])
        rr = len(inside)
    else:
        first = last = -1
        phi = span = t_d = t_w = w_free = math.nan
        rr = 0
    row = (
        sim.time_s - t0_s,
        probe_slid_m,
        phi,
        span,
        first,
        last,
        t_d,
        t_w,
        float(tens[0]),
        w_speed,
        w_free,
        rr,
        normal,
    )
    return row, ends[-1]


# ---------------------------------------------------------------------------- the mission


def fly(sc: Scenario, seed: int, controller: str, swing: str, hang_sample_s: float) -> dict:
    """One mission as twin/mission.py flies it (``mission_run``'s phases, in its order), with
    the flip's (and the hang's first ``hang_sample_s``) series recorded by the slip probe."""
    from tetherperch.flip.evaluate import make_controller
    from tetherperch.kit.design import design_summary
    from tetherperch.twin.approach_record import flip_start
    from tetherperch.twin.mission import flip_leg, prepare_mission
    from tetherperch.twin.phases import SlipProbe, fly_approach, fly_flip, fly_to_flip, hang
    from tetherperch.twin.rope import spare_wrap_m

    ms = prepare_mission(sc, swing, seed)
    f, mt = ms.flight, ms.track
    sim = f.sim
    need = design_summary(sc).wraps_to_hold
    app = fly_approach(f, mt.track, mt.t_wrap_end_s, need if math.isfinite(need) else 1.0)
    out = {"seed": seed, "wound_turns": app.wound_turns, "series": None, "start": None}
    if app.outcome is not None:
        return {**out, "outcome": str(app.outcome)}
    leg = flip_leg(sc, np.asarray(sim.drone()[0]), mt.track.pos_m[-1], sim.time_s)
    outcome = fly_to_flip(f, leg)
    if outcome is not None:
        return {**out, "outcome": str(outcome)}
    start = flip_start(f)
    series = Series()
    t0 = sim.time_s

    class Probe(SlipProbe):
        """The slip test's probe, sampling the rope each time the flip or hang asks it."""

        def slid_m(self) -> float:
            s = super().slid_m()
            if sim.time_s - t0 <= self.until_s:
                series.rows.append(sample(sim, s, t0)[0])
            return s

    probe = Probe(sim)
    probe.until_s = math.inf
    limit = max(sc.twin.slip_tolerance_m, spare_wrap_m(sc, app.wound_turns))
    flip = fly_flip(f, make_controller(controller, sc), probe, spare_wrap_m(sc, app.wound_turns))
    end = str(flip.outcome) if flip.outcome is not None else None
    if end is None:
        probe.until_s = sim.time_s - t0 + hang_sample_s
        end = str(hang(f, probe, flip.roll_setpoint_rad).outcome)
    return {
        **out,
        "outcome": end,
        "series": series.array(),
        "start": start,
        "slide_limit_m": limit,
        "flip_s": flip.disarm_time_s,
    }


# ---------------------------------------------------------------------------- the analysis


def mdp_flips(sc: Scenario, runs: list[dict], controller: str) -> dict[int, dict]:
    """The MDP's flip from each run's twin flip start (twin/agreement.py's rule): its end,
    peak (20 ms mean) tension and the time of that peak."""
    from tetherperch.flip.dynamics import FlipParams, make_state
    from tetherperch.flip.env import failure_names
    from tetherperch.flip.evaluate import make_controller, run_episodes
    from tetherperch.twin.agreement import mdp_class

    flown = [r for r in runs if r["start"] is not None]
    if not flown:
        return {}
    params = FlipParams.from_scenario(sc)
    out = {}
    for r in flown:  # one at a time: record=0 keeps each episode's tension series
        s = r["start"]
        slack = 0.0 if not math.isfinite(s.slack_m) else max(s.slack_m, 0.0)
        state = make_state(params, [s.pos_m], [s.vel_mps], [s.roll_rad], slack_m=slack)
        b = run_episodes(
            sc, make_controller(controller, sc), np.array([r["seed"]]), record=0, start=state
        )
        tr = b.trajectory
        tens = np.asarray(tr.tension_n) if tr is not None else np.array([math.nan])
        t = np.asarray(tr.time_s) if tr is not None else np.array([math.nan])
        k = int(np.nanargmax(tens))
        out[r["seed"]] = {
            "end": mdp_class(
                str(failure_names(b.failure)[0]), bool(np.isfinite(b.disarm_time_s[0]))
            ),
            "peak_n": float(b.peak_tension_n[0]),
            "peak_t_s": float(t[k]),
            "limit_n": params.capstan_limit_n,
        }
    return out


def onset_index(s: dict[str, np.ndarray], onset_m: float) -> int:
    """The tick where the slide first exceeds ``onset_m`` above its start value (-1: never)."""
    rise = s["slid_m"] - s["slid_m"][0]
    hit = np.flatnonzero(rise > onset_m)
    return int(hit[0]) if hit.size else -1


def twenty_ms_peak(s: dict[str, np.ndarray], sc: Scenario, key: str = "t_drone_n") -> float:
    """The highest mean of ``key`` over the MDP's control steps (1 / flip.control_rate_hz)."""
    t, v = s["t_s"], s[key]
    step = 1.0 / sc.flip.control_rate_hz
    k = np.floor((t - 1e-9) / step).astype(int)
    means = [np.nanmean(v[k == i]) for i in np.unique(k) if np.any(np.isfinite(v[k == i]))]
    return float(np.nanmax(means)) if means else math.nan


def summarize(sc: Scenario, run: dict, mdp: dict | None, onset_m: float) -> dict:
    """One table row (module docstring)."""
    mu = sc.tether.friction_coefficient
    row = {
        "seed": run["seed"],
        "twin": run["outcome"],
        "mdp": mdp["end"] if mdp else None,
        "wound_turns": run["wound_turns"],
    }
    s = run["series"]
    if s is None or not len(s["t_s"]):
        return row
    flip = s["t_s"] <= (run["flip_s"] if math.isfinite(run.get("flip_s", math.nan)) else math.inf)
    cap = np.exp(mu * s["phi_rad"])
    use = s["t_drone_n"] / (s["t_weight_n"] * cap)
    k = onset_index(s, onset_m) if run["outcome"] == "slip" else -1
    at = "onset" if k >= 0 else "max_use"
    if k < 0:
        k = int(np.nanargmax(np.where(flip, use, np.nan)))
    w = s["t_weight_n"]
    lo = max(k - 25, 0)  # the 50 ms before the row's tick
    k_peak = int(np.nanargmax(np.where(flip, s["t_drone_n"], np.nan)))
    rate = np.gradient(s["slid_m"], s["t_s"]) if len(s["t_s"]) > 1 else np.zeros(1)
    sliding = flip & (rate > SLIDING_MPS) & np.isfinite(s["phi_rad"] * s["t_weight_n"])
    if sliding.any():
        t_d, t_w = float(np.mean(s["t_drone_n"][sliding])), float(np.mean(w[sliding]))
        phi_s = float(np.mean(s["phi_rad"][sliding]))
        ratio_s = t_d / t_w
        slide = {
            "sliding_ticks": int(sliding.sum()),
            "sliding_t_drone_n": t_d,
            "sliding_t_weight_n": t_w,
            "sliding_phi_turns": phi_s / (2 * math.pi),
            "sliding_ratio": ratio_s,
            "sliding_exp_mu_phi": math.exp(mu * phi_s),
            "sliding_mu": math.log(ratio_s) / phi_s if ratio_s > 0 else math.nan,
        }
    else:
        slide = {"sliding_ticks": 0}
    row.update(
        {
            "at": at,
            "t_s": float(s["t_s"][k]),
            "phi_turns": float(s["phi_rad"][k] / (2 * math.pi)),
            "polar_span_turns": float(s["polar_span_rad"][k] / (2 * math.pi)),
            "pressed": (int(s["first"][k]), int(s["last"][k])),
            "t_drone_n": float(s["t_drone_n"][k]),
            "t_weight_n": float(w[k]),
            "t_weight_min_50ms_n": float(np.nanmin(w[lo : k + 1])),
            "ratio": float(s["t_drone_n"][k] / w[k]),
            "exp_mu_phi": float(cap[k]),
            "use": float(use[k]),
            "weight_speed_mps": float(s["weight_speed_mps"][k]),
            "weight_free_m": float(s["weight_free_m"][k]),
            "rope_rope": int(s["rope_rope"][k]),
            "peak_t_drone_n": float(s["t_drone_n"][k_peak]),
            "peak_t_drone_t_s": float(s["t_s"][k_peak]),
            "peak_t_drone_20ms_n": twenty_ms_peak({k2: v[flip] for k2, v in s.items()}, sc),
            "phi_turns_at_peak": float(s["phi_rad"][k_peak] / (2 * math.pi)),
            "phi_turns_start": float(s["phi_rad"][0] / (2 * math.pi)),
            "min_phi_turns_flip": float(np.nanmin(s["phi_rad"][flip]) / (2 * math.pi)),
            "max_use_flip": float(np.nanmax(use[flip])),
            "slid_m": float(s["slid_m"][-1] - s["slid_m"][0]),
            "slide_limit_m": run["slide_limit_m"],
            "weight_speed_max_mps": float(np.nanmax(s["weight_speed_mps"][flip])),
            **slide,
        }
    )
    if mdp:
        g = sc.world.gravity_mps2
        hold_wound = sc.tether.weight_mass_kg * g * math.exp(mu * 2 * math.pi * run["wound_turns"])
        row.update(
            {
                "mdp_peak_n": mdp["peak_n"],
                "mdp_peak_t_s": mdp["peak_t_s"],
                "mdp_limit_n": mdp["limit_n"],
                "hold_at_wound_n": hold_wound,
            }
        )
    return row


def _f(x, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def table(rows: list[dict]) -> str:
    """The rows as one markdown table (module docstring)."""
    cols = (
        ("seed", lambda r: str(r["seed"])),
        ("twin / MDP", lambda r: f"{r['twin']} / {r.get('mdp') or '-'}"),
        ("wound [turns]", lambda r: _f(r["wound_turns"], ".2f")),
        ("phi start [turns]", lambda r: _f(r.get("phi_turns_start"), ".2f")),
        ("row at", lambda r: f"{r.get('at', '-')} {_f(r.get('t_s'), '.3f')} s"),
        ("phi [turns]", lambda r: _f(r.get("phi_turns"), ".2f")),
        (
            "T_drone peak 2 / 20 ms [N]",
            lambda r: (
                f"{_f(r.get('peak_t_drone_n'), '.1f')} / {_f(r.get('peak_t_drone_20ms_n'), '.1f')}"
            ),
        ),
        ("T_drone [N]", lambda r: _f(r.get("t_drone_n"), ".1f")),
        ("T_weight [N]", lambda r: _f(r.get("t_weight_n"), ".2f")),
        ("ratio", lambda r: _f(r.get("ratio"), ".1f")),
        ("exp(mu phi)", lambda r: _f(r.get("exp_mu_phi"), ".1f")),
        (
            "weight: peak speed [m/s], free end [m]",
            lambda r: (
                f"{_f(r.get('weight_speed_max_mps'), '.2f')}, {_f(r.get('weight_free_m'), '.2f')}"
            ),
        ),
        (
            "sliding: ratio / exp(mu phi), mu",
            lambda r: (
                "-"
                if not r.get("sliding_ticks")
                else f"{_f(r['sliding_ratio'], '.1f')} / {_f(r['sliding_exp_mu_phi'], '.1f')}, "
                f"{_f(r['sliding_mu'], '.3f')}"
            ),
        ),
        ("MDP peak 20 ms [N]", lambda r: _f(r.get("mdp_peak_n"), ".1f")),
        ("m_w g exp(mu 2pi wound) [N]", lambda r: _f(r.get("hold_at_wound_n"), ".1f")),
    )
    lines = [
        "| " + " | ".join(c[0] for c in cols) + " |",
        "|" + "---|" * len(cols),
    ]
    lines += ["| " + " | ".join(c[1](r) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS))
    ap.add_argument("--controller", default="baseline")
    ap.add_argument("--swing", default="figure8", choices=("figure8", "inplane"))
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--onset-mm", type=float, default=5.0)
    ap.add_argument("--hang-sample-s", type=float, default=0.5)
    ap.add_argument("--series", type=Path, default=None, help="write each seed's series here")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if any(s < 0 for s in args.seeds):
        print(f"--seeds {args.seeds}: expected seeds >= 0", file=sys.stderr)
        return 2
    if not args.onset_mm > 0.0:
        print(f"--onset-mm {args.onset_mm!r}: expected a length > 0 mm", file=sys.stderr)
        return 2
    try:
        sc = load_scenario(args.preset, sets=args.sets)
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    runs = []
    for seed in args.seeds:
        runs.append(fly(sc, seed, args.controller, args.swing, args.hang_sample_s))
        print(
            f"seed {seed}: {runs[-1]['outcome']} [{time.perf_counter() - t0:.0f} s]",
            file=sys.stderr,
            flush=True,
        )
    mdp = mdp_flips(sc, runs, args.controller)
    rows = [summarize(sc, r, mdp.get(r["seed"]), 1e-3 * args.onset_mm) for r in runs]
    if args.series is not None:
        from tetherperch.io import write_text_atomic

        args.series.mkdir(parents=True, exist_ok=True)
        for r in runs:
            if r["series"] is None:
                continue
            s = r["series"]
            text = ",".join(COLUMNS) + "\n"
            text += "\n".join(
                ",".join(f"{s[c][i]:.6g}" for c in COLUMNS) for i in range(len(s["t_s"]))
            )
            write_text_atomic(args.series / f"seed_{r['seed']}.csv", text + "\n")
    if args.json:
        print(json.dumps({"sets": args.sets, "rows": rows}, indent=1, default=str))
    else:
        print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
