"""What every figure shares: config keys in words with units, angles in degrees, and text
that can be read on the colour behind it.

- :data:`CONFIG_LABELS`: an axis label for every Scenario key a sweep may vary
  (``branch.diameter_m`` -> ``"branch diameter [m]"``), built from the Scenario's fields and
  their ``unit`` metadata (:mod:`tetherperch.config`), so a new field gets its label.
- :data:`ANGLE_UNIT`: angles on the axes of the plan and mission figures are in degrees,
  what flight logs and ground stations show (docs/assumptions.md, "Figures").
- :func:`text_colour`: black or white, whichever contrasts more with a background (the
  relative luminance and contrast ratio of WCAG 2.1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields

import numpy as np

from tetherperch.config import ALIASES, Scenario

__all__ = [
    "ANGLE_UNIT",
    "CONFIG_LABELS",
    "angle_label",
    "config_label",
    "contrast_ratio",
    "relative_luminance",
    "text_colour",
]

#: The unit of every angle drawn on an axis of the plan and mission figures.
ANGLE_UNIT = "deg"

# The unit a field's name ends in (tetherperch's naming), longest first: the label shows the
# unit of the field's metadata instead.
_UNIT_SUFFIXES = (
    "_rpm_per_v",
    "_n_m2_s",
    "_n_m2",
    "_kg_m2",
    "_kg_m3",
    "_kg_m",
    "_rad_s",
    "_mps2",
    "_mps",
    "_mah",
    "_hz",
    "_rad",
    "_kg",
    "_m",
    "_s",
    "_n",
    "_j",
    "_w",
    "_v",
    "_g",
)
# Where the field's name read as words says less than the paper's symbol or term.
_WORDS = {
    "flip.t_max_s": "flip episode length t_max",
    "flip.t_i_s": "flip R1 fade start t_I",
    "tether.weight_mass_kg": "sensor weight mass",
    "tether.weight_mass_min_kg": "sensor weight mass, least",
    "tether.weight_mass_max_kg": "sensor weight mass, most",
    "tether.weight_radius_m": "sensor weight radius",
    "tether.wraps": "tether wraps n",
    "tether.friction_coefficient": "tether friction coefficient mu",
    "learn.gamma": "SAC discount gamma",
    "learn.tau": "SAC target update tau",
    "twin.impratio": "twin MuJoCo impratio",
    "drone.motor_kv_rpm_per_v": "drone motor KV",
    "approach.hold_s": "approach hold time",
    "approach.to_flip_s": "approach time to the flip start",
    "approach.figure8_amplitude_m": "approach figure-of-eight amplitude",
    "twin.impact_s": "twin impact phase time",
    "twin.hang_s": "twin hang time",
    "twin.perturb_gust_n": "twin gust force",
    "twin.perturb_gust_s": "twin gust duration",
}


def _words(key: str, unit: str) -> str:
    """``section.field_unit`` as words: the section, then the field without its unit suffix."""
    if key in _WORDS:
        return _WORDS[key]
    section, _, name = key.partition(".")
    if unit:
        name = next((name[: -len(s)] for s in _UNIT_SUFFIXES if name.endswith(s)), name)
    return f"{section} {name.replace('_', ' ')}"


def _build_labels() -> dict[str, str]:
    """Every ``section.field`` of the Scenario and every alias, as ``words [unit]``."""
    units: dict[str, str] = {}
    for sec in fields(Scenario):
        obj = getattr(Scenario(), sec.name)
        if not hasattr(obj, "__dataclass_fields__"):
            continue  # the Scenario's name
        for f in fields(obj):
            units[f"{sec.name}.{f.name}"] = str(f.metadata.get("unit", ""))
    for alias, (target, _) in ALIASES.items():
        units[alias] = units[target]  # the factor of an alias keeps the unit (radius -> diameter)
    return {k: _words(k, u) + (f" [{u}]" if u else "") for k, u in units.items()}


#: Axis label of each Scenario key (``section.field``) and alias: words, unit in brackets.
CONFIG_LABELS: dict[str, str] = _build_labels()


def config_label(key: str) -> str:
    """The axis label of a Scenario key; the key itself where it is none (a table's own
    column)."""
    return CONFIG_LABELS.get(key, key)


def angle_label(what: str) -> str:
    """``what [deg]``: the label of an axis that shows angles (:data:`ANGLE_UNIT`)."""
    return f"{what} [{ANGLE_UNIT}]"


def relative_luminance(rgb: Sequence[float]) -> float:
    """WCAG 2.1 relative luminance of an sRGB colour with channels in [0, 1] (alpha ignored)."""
    c = np.ravel(np.asarray(rgb, dtype=float))[:3]
    lin = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return float(lin @ np.array([0.2126, 0.7152, 0.0722]))


def contrast_ratio(a: Sequence[float], b: Sequence[float]) -> float:
    """WCAG 2.1 contrast ratio of two colours, from 1 (equal) to 21 (black on white)."""
    la, lb = sorted((relative_luminance(a), relative_luminance(b)), reverse=True)
    return (la + 0.05) / (lb + 0.05)


def text_colour(background: Sequence[float]) -> str:
    """``"white"`` on a dark background, ``"black"`` on a light one: whichever contrasts
    more (at least 4.6:1 on any colour)."""
    white = contrast_ratio(background, (1.0, 1.0, 1.0))
    black = contrast_ratio(background, (0.0, 0.0, 0.0))
    return "white" if white > black else "black"
