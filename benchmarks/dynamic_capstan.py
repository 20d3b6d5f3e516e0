"""The capstan in motion: which part of the twin's rope loses friction (issue 17, part 3).

Runs ``twin.studies.dynamic_capstan_study`` (the rope wound about 1.5 turns on the branch,
the weight on a 0.3 m free end, the drone side pulled up a ramp to 20 N over 0.3 s), with
the weight at rest and swinging sideways at 1 m/s, for each variant of the twin: the
Scenario's defaults and one change at a time. A variant is ``LABEL:KEY=VALUE,KEY=VALUE``:
keys are Scenario fields (``twin.segments=96``) or, with the prefix ``mj.``, a change to
the compiled MuJoCo model the Scenario has no field for: ``mj.cone=pyramidal`` (MuJoCo's
friction cone), ``mj.condim=4`` or ``6`` (the rope's and the branch's contact dimension).

Run (a few seconds a variant on one core; one process)::

    .venv/bin/python benchmarks/dynamic_capstan.py                      # the candidates
    .venv/bin/python benchmarks/dynamic_capstan.py --variant "N 96:twin.segments=96" --json
    .venv/bin/python benchmarks/dynamic_capstan.py --pull-end-n 35 --ramp-s 0.5

Prints one markdown table, a row per variant and swing speed: when the wound rope had slid
``--onset-mm`` round the branch, the mean T_drone / T_weight over the 20 ms before, exp(mu
phi) at the phi of that window, the friction coefficient the ratio implies (ln(ratio) /
phi), the highest ratio held before the onset, the deepest capsule centre inside the branch,
and whether the case stayed stable. ``--json`` prints the same rows as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from tetherperch.config import ConfigError, load_scenario

#: The candidates of issue 17, part 3, one change each (docs/twin.md names the defaults).
CANDIDATES = (
    "defaults:",
    "N 72 (shorter chords):twin.segments=72",
    "N 96 (shorter chords):twin.segments=96",
    "one chain of 48 (no junctions):twin.subchain_segments=48",
    "impratio 30 (harder friction):twin.impratio=30",
    "noslip 20:twin.noslip_iterations=20",
    "contact time constant 4 ms (softer):twin.contact_timeconst_s=0.004",
    "contact dmax 0.99 (softer):twin.contact_dmax=0.99",
    "condim 4:mj.condim=4",
    "pyramidal cone:mj.cone=pyramidal",
    "EI 0:tether.bending_stiffness_n_m2=0",
    "EI 1e-4 (10x):tether.bending_stiffness_n_m2=1e-4",
    "bending damping 0:tether.bending_damping_n_m2_s=0",
    "armature 1e-6:twin.rope_armature_kg_m2=1e-6",
    "armature 3e-5:twin.rope_armature_kg_m2=3e-5",
)

_MJ_KEYS = {"mj.cone": ("elliptic", "pyramidal"), "mj.condim": ("1", "3", "4", "6")}


def parse_variant(text: str) -> tuple[str, list[str], dict[str, str]]:
    """``LABEL:KEY=VALUE,...`` -> (label, Scenario sets, MuJoCo changes). Raises ValueError
    with one line naming the variant."""
    label, sep, rest = text.partition(":")
    if not sep or not label.strip():
        raise ValueError(f"--variant {text!r}: expected LABEL:KEY=VALUE[,KEY=VALUE...]")
    sets, mj = [], {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"--variant {text!r}: {item!r} is not KEY=VALUE")
        if key.startswith("mj."):
            if key not in _MJ_KEYS or value not in _MJ_KEYS[key]:
                allowed = ", ".join(f"{k}={'|'.join(v)}" for k, v in _MJ_KEYS.items())
                raise ValueError(f"--variant {text!r}: {item!r}; expected one of {allowed}")
            mj[key] = value
        else:
            sets.append(item)
    return label.strip(), sets, mj


def _model_hook(mj: dict[str, str]):
    """A function that applies the ``mj.`` changes to a compiled TwinModel."""
    import mujoco

    def hook(tm) -> None:
        m = tm.model
        if "mj.cone" in mj:
            m.opt.cone = {
                "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC,
                "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL,
            }[mj["mj.cone"]]
        if "mj.condim" in mj:
            c = int(mj["mj.condim"])
            m.geom_condim[tm.segment_geoms] = c
            m.geom_condim[tm.branch_geom] = c

    return hook


def run_variant(text: str, args, preset: str) -> list[dict]:
    """The rows of one variant (one per swing speed)."""
    import tetherperch.twin.studies as studies

    label, sets, mj = parse_variant(text)
    sc = load_scenario(preset, sets=sets)
    build = studies.build_model
    if mj:  # the study builds its own model: change it as it is built
        hook = _model_hook(mj)

        def build_changed(scenario, **kwargs):
            tm = build(scenario, **kwargs)
            hook(tm)
            return tm

        studies.build_model = build_changed
    rows = []
    try:
        for v in args.swing_mps:
            t0 = time.perf_counter()
            r = studies.dynamic_capstan_study(
                sc,
                wound_rad=2.0 * math.pi * args.wound_turns,
                free_end_m=args.free_end_m,
                swing_mps=v,
                pull_end_n=args.pull_end_n,
                ramp_s=args.ramp_s,
                onset_m=1e-3 * args.onset_mm,
            )
            rows.append(
                {
                    "variant": label,
                    "sets": sets + [f"{k}={v2}" for k, v2 in mj.items()],
                    "swing_mps": v,
                    "wound_turns": r.wound_rad / (2.0 * math.pi),
                    "free_end_m": r.free_end_m,
                    "slipped": r.slipped,
                    "onset_s": r.onset_s,
                    "onset_ratio": r.onset_ratio,
                    "onset_phi_turns": r.onset_phi_rad / (2.0 * math.pi),
                    "exp_mu_phi": r.capstan_ratio,
                    "implied_mu": r.implied_mu,
                    "max_ratio_held": r.max_ratio_held,
                    "max_penetration_m": r.max_penetration_m,
                    "stable": r.finite,
                    "wall_s": time.perf_counter() - t0,
                }
            )
    finally:
        studies.build_model = build
    return rows


def _f(x, fmt: str) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def table(rows: list[dict]) -> str:
    """The rows as one markdown table (module docstring)."""
    head = (
        "| variant | swing [m/s] | onset [s] | ratio | exp(mu phi) | phi [turns] | implied mu "
        "| max held | deepest centre [mm] | stable |"
    )
    lines = [head, "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        lines.append(
            f"| {r['variant']} | {r['swing_mps']:.1f} | "
            f"{_f(r['onset_s'], '.3f') if r['slipped'] else 'held'} | "
            f"{_f(r['onset_ratio'], '.2f')} | {_f(r['exp_mu_phi'], '.2f')} | "
            f"{_f(r['onset_phi_turns'], '.2f')} | {_f(r['implied_mu'], '.3f')} | "
            f"{_f(r['max_ratio_held'], '.2f')} | {_f(1e3 * r['max_penetration_m'], '.2f')} | "
            f"{'yes' if r['stable'] else 'no'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", action="append", default=None, metavar="LABEL:KEY=VALUE,...")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--swing-mps", type=float, nargs="+", default=[0.0, 1.0])
    ap.add_argument("--wound-turns", type=float, default=1.5)
    ap.add_argument("--free-end-m", type=float, default=0.3)
    ap.add_argument("--pull-end-n", type=float, default=20.0)
    ap.add_argument("--ramp-s", type=float, default=0.3)
    ap.add_argument("--onset-mm", type=float, default=5.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    checks = (
        ("--wound-turns", args.wound_turns, 0.5, "turns"),
        ("--free-end-m", args.free_end_m, 0.0, "m"),
        ("--pull-end-n", args.pull_end_n, 0.0, "N"),
        ("--ramp-s", args.ramp_s, 0.0, "s"),
        ("--onset-mm", args.onset_mm, 0.0, "mm"),
    )
    for name, value, low, unit in checks:
        if not (math.isfinite(value) and value > low):
            print(f"{name} {value!r}: expected a number > {low} {unit}", file=sys.stderr)
            return 2
    if not all(math.isfinite(v) for v in args.swing_mps):
        print(f"--swing-mps {args.swing_mps}: expected finite speeds", file=sys.stderr)
        return 2
    variants = args.variant or list(CANDIDATES)
    try:
        for v in variants:
            _, sets, _ = parse_variant(v)
            load_scenario(args.preset, sets=sets)
    except (ValueError, ConfigError) as exc:
        print(str(exc).splitlines()[0], file=sys.stderr)
        return 2
    rows = []
    for v in variants:
        try:
            rows += run_variant(v, args, args.preset)
        except (ValueError, ConfigError) as exc:  # a rope too short for the wrap asked
            print(str(exc).splitlines()[0], file=sys.stderr)
            return 2
        print(f"{rows[-1]['variant']}: done", file=sys.stderr, flush=True)
    if args.json:
        print(json.dumps({"rows": rows}, indent=1))
    else:
        print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
