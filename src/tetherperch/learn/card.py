"""The model card of a shipped policy: how it was made and how it scores (500 episodes)."""

from __future__ import annotations

import platform
from pathlib import Path
from typing import Any

from tetherperch.io import write_text_atomic

__all__ = ["model_card"]

_ROWS = (
    ("success rate", "success_rate", "{:.1%}"),
    ("mean return (w1 = 0.2, w2 = 0.8)", "mean_return", "{:.1f}"),
    ("mean time to disarm [s]", "mean_time_to_disarm_s", "{:.3f}"),
    ("mean energy [J]", "mean_energy_j", "{:.1f}"),
)


def _table(t: dict[str, Any]) -> list[str]:
    lines = ["| | baseline | policy | policy / baseline |", "| --- | ---: | ---: | ---: |"]
    for label, key, fmt in _ROWS:
        b, p, r = t["baseline"][key], t["policy"][key], t["ratios"][key]
        lines.append(f"| {label} | {fmt.format(b)} | {fmt.format(p)} | {r:.3f} |")
    fb, fp = t["baseline"]["failures"], t["policy"]["failures"]
    for cause in fb:
        lines.append(f"| failures: {cause} | {fb[cause]} | {fp[cause]} | |")
    return lines


def model_card(info: dict[str, Any], path: str | Path) -> Path:
    """Write the card (Markdown) from a ``benchmarks/train_flip.py --json`` report."""
    v = info["versions"]
    lines = [
        "# Model card: tetherperch flip policy (`flip_sac.safetensors`)",
        "",
        "SAC actor (trained with stable-baselines3, stored weights-only in safetensors with its",
        "metadata, format `tetherperch-policy/1`, docs/security.md) for the flip-over manoeuvre of",
        "the paper (§III-B):",
        "observation (y, z, roll, vy, vz) -> roll set-point change / flip.max_roll_step_rad.",
        "",
        "## How it was made",
        "",
        f"- command: `{info['command']}`",
        f"- seed: {info['seed']}; timesteps: {info['timesteps']}; the best evaluation during",
        f"  training, kept at {info['best_timesteps']} steps",
        f"- wall time: {info['wall_s']:.0f} s on {info['machine']}",
        f"- env {info['env_s']:.0f} s, SAC updates {info['update_s']:.0f} s, evaluation "
        f"{info['eval_s']:.0f} s",
        *(
            [
                f"- polished by the evolution strategy on the score (learn.polish) for "
                f"{info['polish_generations']} generations, {info.get('polish_s', 0.0):.0f} s"
            ]
            if info.get("polish_generations")
            else []
        ),
        *(
            [
                f"- all five targets first met by an evaluation during training (after "
                f"learn.confirm_episodes) at {info['targets_first_met_timesteps']} steps, "
                f"{info['time_to_targets_s']:.0f} s into the run"
            ]
            if info.get("time_to_targets_s") is not None
            else []
        ),
        f"- versions: tetherperch {v.get('tetherperch', '?')}, torch {v['torch']}, "
        f"stable-baselines3 {v['stable_baselines3']}, gymnasium {v.get('gymnasium', '?')}, "
        f"numpy {v.get('numpy', '?')}, Python {platform.python_version()}",
        "- Scenario: the paper preset with the `[learn]` defaults, but for what the command "
        "sets (docs/learning.md)",
        "",
        "## Evaluation: 500 episodes each, seeds 0..499, final weights (0.2, 0.8)",
        "",
        "Re-run: `tetherperch flip --controller both --episodes 500 [--randomize] --json`.",
        "",
        "### Nominal scenario",
        "",
        *_table(info["table"]["nominal"]),
        "",
        "### Randomised (training ranges, `--randomize`)",
        "",
        *_table(info["table"]["randomised"]),
        "",
        "## Targets of issue 4",
        "",
        *[f"- {'met' if ok else '**NOT met**'}: {k}" for k, ok in info["targets_met"].items()],
        "",
    ]
    if info.get("notes"):
        lines += ["## Notes", "", *info["notes"], ""]
    path = Path(path)
    write_text_atomic(path, "\n".join(lines))
    return path
