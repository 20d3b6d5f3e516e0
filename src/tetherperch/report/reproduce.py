"""The reproduce report: each claim of the paper against this project's number (issue 6).

Pure functions from one run's results to the rows of ``report.md``: the design summary
(§III-A Eq. 1 contact angle, §V-A wrap time, Fig. 3, 5), the flip evaluation (§V-B reward
over the baseline, Fig. 7), the twin's whole missions (§V-C: approach, wrap, flip, disarm,
hang; the 16/21), the energy budget (§III-C flight time, §VI break-even, Fig. 10). Nothing
here computes physics: every number of "ours" is read from a result passed in, so a report
states what that run found.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

from tetherperch.learn.targets import TARGETS
from tetherperch.physics.design import PAPER_CONTACT_ANGLE_RAD, PAPER_WRAP_TIME_S

if TYPE_CHECKING:
    from tetherperch.flip.evaluate import FlipEvaluation
    from tetherperch.kit.design import DesignSummary
    from tetherperch.kit.energy import EnergyBudget

__all__ = [
    "ABOUT",
    "Claim",
    "FigureEntry",
    "Report",
    "ScheduleOnly",
    "TwinMissions",
    "build_claims",
    "twin_missions",
]

#: "about", "roughly", "at least": ours agrees when within this share of the paper's number.
ABOUT = 0.10
#: The contact angle agrees to this many radians.
ANGLE_TOL_RAD = 1e-3
#: §V-B: "a performance improvement of about 18 % above the baseline" (issue 4's target).
PAPER_REWARD_RATIO = TARGETS.return_ratio
#: §V-C: "Sixteen out of these twenty-one attempts resulted in successful perching".
PAPER_PERCHED = (16, 21)
#: The twin's perched share agrees with the paper's 16/21 within this many percentage points.
PERCHED_TOL = 0.15
#: §III-C: "we assume that the tether increases the weight of the drone by 8 %".
PAPER_ADDED_MASS_FRACTION = 0.08
#: §III-C: "an increase in weight of approximately 8 % reduces flight time by roughly 12 %".
PAPER_FLIGHT_TIME_LOSS = 0.12
#: §VI: "necessitating at least 12 % perching time to achieve energy-saving benefits".
PAPER_BREAK_EVEN_SHARE = 0.12
#: §V-A: the rectangular branch's equivalent radius.
PAPER_BRANCH_RADIUS_M = 0.036
#: §V-A: three wraps.
PAPER_WRAPS = 3

AGREES, DIFFERS, NOT_COMPARABLE, NOT_RUN = "agrees", "differs", "not comparable", "not run"


@dataclass(frozen=True)
class Claim:
    """One row of the report's table: a claim of the paper against ours."""

    key: str  # stable id (report.json)
    claim: str  # what the paper says, with its section
    paper: str  # the paper's number, as printed
    ours: str  # ours, formatted from ``values``
    command: str  # the command whose output gives ours
    keys: tuple[str, ...]  # where in that output (its --json keys)
    status: str  # AGREES, DIFFERS, NOT_COMPARABLE or NOT_RUN
    why: str  # one line: why ours differs, or what it is
    values: dict[str, Any]  # the numbers ``ours`` is made of, under their --json keys


@dataclass(frozen=True)
class FigureEntry:
    """One paper figure: the file this run wrote for it, or why none."""

    figure: str  # "Fig. 3"
    shows: str  # what the file shows
    file: str | None  # relative to the report's folder; None: not made
    source: str  # the function or command that drew it
    note: str = ""  # how it differs from the paper's, or why it was not made


@dataclass(frozen=True)
class TwinMissions:
    """Whole missions in the MuJoCo twin (approach, wrap, flip, disarm, hang; §V-C), one per
    seed: the rows of :func:`tetherperch.twin.mission.mission_batch`, as columns."""

    controller: str  # the flip controller
    swing: str  # "inplane" or "figure8"
    seeds: tuple[int, ...]
    outcomes: tuple[str, ...]  # twin.mission.MISSION_OUTCOMES, one per seed
    wraps: tuple[float, ...]  # turns of the weight round the branch
    wound_turns: tuple[float, ...]  # rope lying on the branch at the end of the wrap hover
    wrap_time_s: tuple[float, ...]  # contact to the weight's last full turn; nan: none
    disarm_time_s: tuple[float, ...]  # mission time of the disarm; nan: never
    flip_energy_j: tuple[float, ...]
    skipped: str = ""  # why they were not run ("" when they were)

    @property
    def perched(self) -> int:
        """Runs whose outcome is ``perched``."""
        return sum(o == "perched" for o in self.outcomes)

    @property
    def mean_wrap_time_s(self) -> float:
        """Mean wrap time over the runs with a full turn (nan: none), as
        ``summarize_missions``."""
        from tetherperch.twin.outcome import mean_of_reached

        return mean_of_reached(self.wrap_time_s)

    @property
    def mean_wraps(self) -> float:
        return sum(self.wraps) / len(self.wraps) if self.wraps else math.nan

    def counts(self) -> dict[str, int]:
        """Outcome -> runs: ``perched`` first, then the failures in the order first seen."""
        out: dict[str, int] = {"perched": self.perched} if self.perched else {}
        for o in self.outcomes:
            if o != "perched":
                out[o] = out.get(o, 0) + 1
        return out


def twin_missions(controller: str, swing: str, rows: Sequence[dict]) -> TwinMissions:
    """Columns of ``mission_batch`` rows (one dict per seed, in seed order)."""

    def col(key: str) -> tuple[float, ...]:
        return tuple(float(r[key]) for r in rows)

    return TwinMissions(
        controller=controller,
        swing=swing,
        seeds=tuple(int(r["seed"]) for r in rows),
        outcomes=tuple(str(r["outcome"]) for r in rows),
        wraps=col("wraps"),
        wound_turns=col("wound_turns"),
        wrap_time_s=col("wrap_time_s"),
        disarm_time_s=col("disarm_time_s"),
        flip_energy_j=col("flip_energy_j"),
    )


def skipped_missions(controller: str, swing: str, why: str) -> TwinMissions:
    """No missions run, and why."""
    return TwinMissions(controller, swing, (), (), (), (), (), (), (), skipped=why)


_SWING_NAMES = {"figure8": "figure-of-eight", "inplane": "in-plane"}


@dataclass(frozen=True)
class ScheduleOnly:
    """What :func:`~tetherperch.report.learn_figures.plot_reward_weights` reads of a
    TrainResult, when only the run's length is known (no applied-weights log)."""

    total_timesteps: int
    timesteps: int
    weights_log: tuple = ()


def _close(ours: float, paper: float, tol: float = ABOUT) -> str:
    if not math.isfinite(ours):
        return DIFFERS
    return AGREES if abs(ours - paper) <= tol * abs(paper) else DIFFERS


def _s(x: float, spec: str, unit: str = "") -> str:
    """``x`` formatted, or 'none' where it is not finite (a wrap that never completes)."""
    return f"{x:{spec}}{unit}" if math.isfinite(x) else "none"


def contact_angle_claim(d: DesignSummary, radius_m: float, command: str) -> Claim:
    """§III-A: "the ideal contact angle for energy minimisation ... pi/2"."""
    ok = math.isfinite(d.contact_angle_rad)
    same = ok and abs(d.contact_angle_rad - PAPER_CONTACT_ANGLE_RAD) <= ANGLE_TOL_RAD
    why = (
        f"the weight's energy at contact is least at θ = {d.contact_angle_rad:.2f} rad here"
        if ok and not same
        else ""
    )
    return Claim(
        key="contact_angle",
        claim="energy-optimal contact angle θ of Eq. 1 (§III-A)",
        paper=f"π/2 = {PAPER_CONTACT_ANGLE_RAD:.3f} rad",
        ours=f"{_s(d.contact_angle_rad, '.3f', ' rad')}: the weight's energy at contact "
        f"{_s(d.contact_energy_j_kg, '.2f', ' J/kg')} against "
        f"{_s(d.min_speed_contact_energy_j_kg, '.2f', ' J/kg')} at the least Eq. 1 speed's "
        f"θ = {_s(d.min_speed_contact_angle_rad, '.2f', ' rad')}; the twin's approach wraps "
        "only near π/2 (docs/geometry.md)",
        command=command,
        keys=("contact_angle_rad",),
        status=AGREES if same else DIFFERS,
        why=why or ("no design on this branch wraps" if not ok else ""),
        values={
            "contact_angle_rad": d.contact_angle_rad,
            "contact_speed_mps": d.contact_speed_mps,
            "paper_contact_speed_mps": d.paper_contact_speed_mps,
            "contact_energy_j_kg": d.contact_energy_j_kg,
            "min_speed_contact_angle_rad": d.min_speed_contact_angle_rad,
            "l1_m": d.l1_m,
        },
    )


def wrap_time_claim(
    d: DesignSummary,
    radius_m: float,
    wrap_margin: float,
    command: str,
    twin: TwinMissions | None = None,
) -> Claim:
    """§V-A: "approximately 1.6 s on average ... to make three wraps" (r = 0.036 m).

    Ours is the design calculator's time; with ``twin`` (missions run) the twin's measured
    mean wrap time is given beside it in the row's text and values."""
    status = _close(d.wrap_time_s, PAPER_WRAP_TIME_S)
    free = d.paper_wrap_time_gravity_free_s
    if status == AGREES:
        why = f"gravity-free at π/2 and its Eq. 1 speed: {_s(free, '.2f', ' s')}"
    else:
        why = (
            f"ours swings the weight under gravity at θ = {d.contact_angle_rad:.2f} rad and "
            f"{wrap_margin:g}x the least taut-wrap speed; the gravity-free time at "
            f"π/2 and its Eq. 1 speed is {_s(free, '.2f', ' s')} (docs/geometry.md)"
        )
    same_branch = abs(radius_m - PAPER_BRANCH_RADIUS_M) < 1e-9 and d.wraps == PAPER_WRAPS
    if not same_branch:
        why += f"; this Scenario: r = {radius_m:.3f} m, {d.wraps} wraps"
    ours = (
        f"{_s(d.wrap_time_s, '.2f', ' s')} ({d.wraps} wraps, r = {radius_m:.3f} m, at "
        f"{d.contact_speed_used_mps:.2f} m/s); gravity-free at π/2: {_s(free, '.2f', ' s')}"
    )
    values = {
        "wrap_time_s": d.wrap_time_s,
        "paper_wrap_time_gravity_free_s": free,
        "contact_speed_used_mps": d.contact_speed_used_mps,
        "wraps": d.wraps,
    }
    if twin is not None and twin.seeds and status != AGREES:
        measured = twin.mean_wrap_time_s
        near = math.isfinite(measured) and _close(measured, PAPER_WRAP_TIME_S) == AGREES
        why += (
            f"; the twin's missions measure {_s(measured, '.2f', ' s')}"
            + (" (within 10 % of the paper's)" if near else "")
            + f" on the weight's side the approach flies ({twin.mean_wraps:.2f} turns)"
        )
    if twin is not None and twin.seeds:
        n = len(twin.seeds)
        ours += (
            f"; twin, {n} {_SWING_NAMES.get(twin.swing, twin.swing)} mission{'s' * (n > 1)}: "
            f"mean {_s(twin.mean_wrap_time_s, '.2f', ' s')} from contact to the weight's last "
            f"full turn ({twin.mean_wraps:.2f} turns, `tetherperch simulate` → "
            "`mean_wrap_time_s`)"
        )
        values["twin_mean_wrap_time_s"] = twin.mean_wrap_time_s
        values["twin_mean_wraps"] = twin.mean_wraps
    return Claim(
        key="wrap_time",
        claim=f"time for {PAPER_WRAPS} wraps on an r = {PAPER_BRANCH_RADIUS_M} m branch (§V-A)",
        paper=f"about {PAPER_WRAP_TIME_S:g} s",
        ours=ours,
        command=command,
        keys=("wrap_time_s", "paper_wrap_time_gravity_free_s"),
        status=status,
        why=why,
        values=values,
    )


def reward_claim(
    baseline: FlipEvaluation, policy: FlipEvaluation, command: str, *, shipped_scenario: bool
) -> Claim:
    """§V-B, Fig. 6: "a performance improvement of about 18 % above the baseline".

    ``shipped_scenario``: the Scenario is the one the shipped policy was trained on.
    """
    b, p = baseline.mean_return, policy.mean_return
    ratio = p / b if b and math.isfinite(b) and math.isfinite(p) else math.nan
    met = math.isfinite(ratio) and ratio >= PAPER_REWARD_RATIO
    w1, w2 = baseline.reward_weights
    why = (
        ""
        if met
        else "R1 pays only very near the baseline's roll, so a closed-loop policy loses most of "
        "it, and R2 pays nearly as much for hovering beside the final point as for disarming "
        "(docs/learning.md, docs/assumptions.md)"
    )
    if not met and not shipped_scenario:
        why = f"the shipped policy was trained on the paper preset, not this Scenario; {why}"
    last = baseline.seed + baseline.episodes - 1
    return Claim(
        key="reward_ratio",
        claim="learned flip's reward over the baseline's (§V-B, Fig. 6)",
        paper=f"about {PAPER_REWARD_RATIO:.2f}x (+{PAPER_REWARD_RATIO - 1:.0%})",
        ours=f"{_s(ratio, '.3f', 'x')} (shipped policy {p:.0f} / baseline {b:.0f}, "
        f"{baseline.episodes} nominal episodes, seeds {baseline.seed}..{last}, "
        f"w1 = {w1:g}, w2 = {w2:g}; success {policy.success_rate:.0%} / "
        f"{baseline.success_rate:.0%})",
        command=command,
        keys=("ratios.mean_return",),
        status=AGREES if met else DIFFERS,
        why=why,
        values={
            "mean_return_ratio": ratio,
            "policy_mean_return": p,
            "baseline_mean_return": b,
            "policy_success_rate": policy.success_rate,
            "baseline_success_rate": baseline.success_rate,
            "episodes": baseline.episodes,
            "seed": baseline.seed,
        },
    )


def perched_claim(twin: TwinMissions, command: str) -> Claim:
    """§V-C: 16 of 21 flown manoeuvres perched; ours: k of K whole missions in the twin.

    Not comparable with fewer than 21 runs (too few to compare a rate); from 21 on, agrees
    when the twin's share is within :data:`PERCHED_TOL` of 16/21."""
    n, k = len(twin.seeds), twin.perched
    paper_k, paper_n = PAPER_PERCHED
    paper_rate = paper_k / paper_n
    swing = _SWING_NAMES.get(twin.swing, twin.swing)
    rate = k / n if n else math.nan
    if twin.skipped:
        ours, status = f"twin missions not run: {twin.skipped}", NOT_RUN
        why = "the twin's whole missions were not flown in this run"
    else:
        counts = ", ".join(f"{o} {c}" for o, c in twin.counts().items())
        ours = (
            f"{k}/{n} whole missions perched in the twin ({swing} swing, {twin.controller} "
            f"flip; {rate:.0%}; {counts})"
        )
        failures = {o: c for o, c in twin.counts().items() if o != "perched"}
        if n < paper_n:
            status = NOT_COMPARABLE
            why = (
                f"{n} run{'s' * (n != 1)} are too few to compare a rate with the paper's "
                f"{paper_n} real flights; `--missions {paper_n}` or more compares it"
            )
        elif abs(rate - paper_rate) <= PERCHED_TOL:
            status = AGREES
            why = f"within {PERCHED_TOL:.0%} points of the paper's {paper_rate:.0%}"
        else:
            status = DIFFERS
            if rate > paper_rate:
                why = (
                    f"the twin perches more often ({rate:.0%} vs {paper_rate:.0%}): its "
                    "perturbations (start, wind-up timing and push, a gust, motion-capture "
                    "noise; ranges in `[twin]`) are not the flight arena's"
                )
            else:
                worst = max(failures, key=lambda o: failures[o])
                why = (
                    f"the twin perches less often ({rate:.0%} vs {paper_rate:.0%}); most "
                    f"failures: {worst} ({failures[worst]} of {n - k})"
                )
    return Claim(
        key="perched",
        claim="flown manoeuvres that perched, flight arena (§V-C)",
        paper=f"{paper_k}/{paper_n}",
        ours=ours,
        command=command,
        keys=("success_rate", "outcomes"),
        status=status,
        why=why,
        values={
            "perched": k,
            "runs": n,
            "success_rate": rate,
            "outcomes": list(twin.outcomes),
            "swing": twin.swing,
            "controller": twin.controller,
        },
    )


def flight_time_claim(e: EnergyBudget, command: str) -> Claim:
    """§III-C: +8 % mass costs roughly 12 % of the flight time (xcopterCalc)."""
    status = _close(e.flight_time_loss, PAPER_FLIGHT_TIME_LOSS)
    if abs(e.added_mass_fraction - PAPER_ADDED_MASS_FRACTION) > 1e-12:
        status = DIFFERS
    momentum = 1.0 - (1.0 + e.added_mass_fraction) ** -1.5
    why = (
        f"ours is momentum theory at a fixed figure of merit, hover power ∝ m^1.5: "
        f"1 - {1 + e.added_mass_fraction:g}^-1.5 = {momentum:.1%}; the paper's comes from "
        f"xcopterCalc's motor and propeller model of another drone; the Scenario's rope "
        f"and weight are {e.kit_mass_fraction_of_preset:.1%} of the drone"
    )
    return Claim(
        key="flight_time_loss",
        claim="flight time lost to the kit's added mass (§III-C)",
        paper=f"{PAPER_ADDED_MASS_FRACTION:.0%} mass: roughly {PAPER_FLIGHT_TIME_LOSS:.0%}",
        ours=f"{e.added_mass_fraction:.0%} mass: {e.flight_time_loss:.1%} "
        f"({e.flight_time_free_s / 60:.2f} → {e.flight_time_kit_s / 60:.2f} min)",
        command=command,
        keys=("added_mass_fraction", "flight_time_loss"),
        status=status,
        why=why,
        values={
            "added_mass_fraction": e.added_mass_fraction,
            "flight_time_loss": e.flight_time_loss,
            "flight_time_free_s": e.flight_time_free_s,
            "flight_time_kit_s": e.flight_time_kit_s,
            "kit_mass_fraction_of_preset": e.kit_mass_fraction_of_preset,
        },
    )


def break_even_claim(e: EnergyBudget, command: str) -> Claim:
    """§VI: "at least 12 % perching time to achieve energy-saving benefits"."""
    return Claim(
        key="break_even",
        claim="perched share of the operating time to break even (§VI, Fig. 10)",
        paper=f"at least {PAPER_BREAK_EVEN_SHARE:.0%}",
        ours=f"{_s(e.break_even_perch_share, '.1%')}",
        command=command,
        keys=("break_even_perch_share",),
        status=_close(e.break_even_perch_share, PAPER_BREAK_EVEN_SHARE),
        why=f"free perching would break even at the flight-time loss ({e.flight_time_loss:.1%}); "
        f"the Scenario's {e.perched_power_w:g} W perched and one {e.perch_manoeuvre_energy_j:g} J "
        f"manoeuvre per battery add the rest; the paper's {PAPER_BREAK_EVEN_SHARE:.0%} equals "
        f"its {PAPER_FLIGHT_TIME_LOSS:.0%} loss, as if perching were free",
        values={
            "break_even_perch_share": e.break_even_perch_share,
            "flight_time_loss": e.flight_time_loss,
            "perched_power_w": e.perched_power_w,
            "perch_manoeuvre_energy_j": e.perch_manoeuvre_energy_j,
        },
    )


@dataclass(frozen=True)
class Commands:
    """The commands that give each claim's number, with the run's Scenario options."""

    design: str
    energy: str
    flip: str
    missions: str


def build_claims(
    design: DesignSummary,
    energy: EnergyBudget,
    flip: dict[str, FlipEvaluation],
    missions: TwinMissions,
    *,
    radius_m: float,
    wrap_margin: float,
    commands: Commands,
    shipped_scenario: bool = True,
) -> tuple[Claim, ...]:
    """Every claim of the paper this project can put a number to, in the paper's order.

    ``shipped_scenario``: the Scenario is the paper preset the shipped policy was trained on.
    """
    return (
        contact_angle_claim(design, radius_m, commands.design),
        wrap_time_claim(design, radius_m, wrap_margin, commands.design, missions),
        reward_claim(
            flip["baseline"], flip["policy"], commands.flip, shipped_scenario=shipped_scenario
        ),
        perched_claim(missions, commands.missions),
        flight_time_claim(energy, commands.energy),
        break_even_claim(energy, commands.energy),
    )


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


@dataclass(frozen=True)
class Report:
    """The whole report: what ``report.md`` and ``report.json`` hold."""

    scenario: str  # the Scenario's name
    command: str  # the command that made the report
    wall_s: float
    claims: tuple[Claim, ...]
    figures: tuple[FigureEntry, ...]
    missions: TwinMissions
    notes: tuple[str, ...] = field(default=())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (non-finite floats are cleaned by the writer)."""
        d = asdict(self)
        d["missions"]["perched"] = self.missions.perched
        d["missions"]["mean_wrap_time_s"] = self.missions.mean_wrap_time_s
        return d

    def markdown(self) -> str:
        """``report.md``: the claims table, the figures, the twin's missions, what is
        missing."""
        agree = sum(c.status == AGREES for c in self.claims)
        lines = [
            "# tetherperch reproduce: the paper's claims against this project",
            "",
            f"Scenario `{self.scenario}`; made by `{self.command}` in {self.wall_s:.1f} s. "
            f"Every number under *ours* comes from this run. {agree} of {len(self.claims)} "
            "claims agree.",
            "",
            f'*agrees*: within {ABOUT:.0%} of the paper\'s "about", "roughly" and '
            f'"at least" numbers, to {ANGLE_TOL_RAD:g} rad for the angle, at least '
            f"{PAPER_REWARD_RATIO:.2f}x for the reward (issue 4's target).",
            "",
            "| claim (paper) | paper | ours | command | status | why |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for c in self.claims:
            where = ", ".join(f"`{k}`" for k in c.keys)
            cells = (c.claim, c.paper, c.ours, f"`{c.command}` → {where}", c.status, c.why)
            lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
        lines += ["", "## Figures", "", "| paper | file | shows | made by | note |"]
        lines.append("| --- | --- | --- | --- | --- |")
        for f in self.figures:
            file = f"[{f.file}]({f.file})" if f.file else "not made"
            row = (f.figure, file, f.shows, f"`{f.source}`", f.note)
            lines.append("| " + " | ".join(_cell(x) for x in row) + " |")
        m = self.missions
        swing = _SWING_NAMES.get(m.swing, m.swing)
        lines += ["", "## The twin's missions (§IV-V, the 16/21 of §V-C)", ""]
        if m.skipped:
            lines.append(f"Not run: {m.skipped}.")
        else:
            lines += [
                f"Whole missions in the MuJoCo twin (approach, {swing} wind-up and throw, wrap, "
                f"the way round, the `{m.controller}` flip, disarm, hang), perturbed by their "
                f"seed; {m.perched}/{len(m.seeds)} perched. The paper's 16/21 are real flights.",
                "",
                "| seed | outcome | turns of the weight | rope wound [turns] | wrap time [s] "
                "| disarm [s] | flip energy [J] |",
                "| ---: | --- | ---: | ---: | ---: | ---: | ---: |",
            ]
            for s, o, w, wt, tw, td, e in zip(
                m.seeds,
                m.outcomes,
                m.wraps,
                m.wound_turns,
                m.wrap_time_s,
                m.disarm_time_s,
                m.flip_energy_j,
                strict=True,
            ):
                lines.append(
                    f"| {s} | {o} | {w:.2f} | {wt:.2f} | {_s(tw, '.2f')} | {_s(td, '.2f')} "
                    f"| {_s(e, '.1f')} |"
                )
            lines += [
                "",
                "Wrap time: first contact to the weight's last full turn; disarm: mission time.",
            ]
        if self.notes:
            lines += ["", "## Not reproduced", ""]
            lines += [f"- {n}" for n in self.notes]
        return "\n".join(lines) + "\n"
