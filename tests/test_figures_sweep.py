"""The sweep's heat maps: axis labels in words and units for every key a sweep accepts, cell
text that reads on its cell, colour bars that say which end is better (report/style.py,
sweep/figures.py)."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from matplotlib import colormaps

from tetherperch.config import ALIASES, Scenario
from tetherperch.report.style import (
    CONFIG_LABELS,
    config_label,
    contrast_ratio,
    relative_luminance,
    text_colour,
)
from tetherperch.sweep import figures as sweep_figures
from tetherperch.sweep.spec import parse_spec


def _sweep_keys() -> list[str]:
    """Every key of every Scenario section, and every alias: what a sweep file may vary."""
    keys = list(ALIASES)
    for sec in fields(Scenario):
        obj = getattr(Scenario(), sec.name)
        if hasattr(obj, "__dataclass_fields__"):
            keys += [f"{sec.name}.{f.name}" for f in fields(obj)]
    return keys


@pytest.mark.parametrize("key", _sweep_keys())
def test_every_key_a_sweep_accepts_has_a_label_in_words(key: str) -> None:
    # the sweep accepts it (a one-point grid of its default value) ...
    target, factor = ALIASES.get(key, (key, 1.0))
    section, _, name = target.partition(".")
    default = getattr(getattr(Scenario(), section), name)
    value = default / factor if isinstance(default, float) else default
    if isinstance(value, int | float):
        parse_spec({"grid": {key: [value]}, "stages": {"design": {}}}, "x.toml")
    # ... and its label is words, not the key: no dots, no underscores, a unit where the
    # field has one
    label = CONFIG_LABELS[key]
    assert config_label(key) == label
    words = label.split(" [")[0]
    assert "." not in words and "_" not in words.replace("t_max", "").replace("t_I", ""), label
    unit = next(
        f.metadata.get("unit", "") for f in fields(getattr(Scenario(), section)) if f.name == name
    )
    if unit:
        assert label.endswith(f"[{unit}]"), label
    else:
        assert "[" not in label, label


def test_labels_read_as_the_paper_speaks() -> None:
    assert CONFIG_LABELS["branch.diameter_m"] == "branch diameter [m]"
    assert CONFIG_LABELS["tether.length_m"] == "tether length [m]"
    assert CONFIG_LABELS["tether.weight_mass_kg"] == "sensor weight mass [kg]"
    assert CONFIG_LABELS["drone.max_roll_rate_rad_s"] == "drone max roll rate [rad/s]"
    assert config_label("point") == "point"  # not a Scenario key: shown as it is


def test_luminance_and_contrast_are_wcag() -> None:
    assert relative_luminance((0, 0, 0)) == 0.0
    assert relative_luminance((1, 1, 1)) == pytest.approx(1.0)
    assert contrast_ratio((0, 0, 0), (1, 1, 1)) == pytest.approx(21.0)
    assert contrast_ratio((0.5, 0.5, 0.5), (0.5, 0.5, 0.5)) == pytest.approx(1.0)
    # WCAG's example: #777 on white is 4.48:1
    assert contrast_ratio((0x77 / 255,) * 3, (1, 1, 1)) == pytest.approx(4.48, abs=0.01)


def test_text_colour_on_a_dark_and_a_light_cell() -> None:
    viridis = colormaps["viridis"]
    dark, light = viridis(0.0), viridis(1.0)  # deep purple, bright yellow
    assert text_colour(dark) == "white"
    assert text_colour(light) == "black"
    assert text_colour((0.85, 0.85, 0.85)) == "black"  # the grey of an empty cell
    # on every colour of both maps the chosen text keeps at least 4.5:1 (WCAG AA)
    for name in ("viridis", "viridis_r"):
        for v in np.linspace(0, 1, 101):
            bg = colormaps[name](v)
            fg = (1, 1, 1) if text_colour(bg) == "white" else (0, 0, 0)
            assert contrast_ratio(bg, fg) >= 4.5, (name, v)


def _rows() -> list[dict]:
    """Four points of (diameter, length), success from 0 to 1 and energies apart, one
    point without an ok trial."""
    rows = []
    for p, (d, length, s, e) in enumerate(
        [(0.04, 1.0, 0.0, np.inf), (0.1, 1.0, 0.5, 3000.0), (0.04, 2.0, 1.0, 900.0)]
    ):
        rows.append(
            {
                "point": p,
                "status": "ok",
                "branch.diameter_m": d,
                "tether.length_m": length,
                "success_rate": s,
                "energy_per_perch_j": e,
            }
        )
    rows.append({"point": 3, "status": "invalid", "branch.diameter_m": 0.1, "tether.length_m": 2.0})
    return rows


@pytest.fixture()
def heatmap_figure(monkeypatch, tmp_path):
    """The heat maps' Figure as :func:`plot_heatmaps` draws it (caught at save)."""
    caught = []
    real = sweep_figures.save_figure

    def keep(fig, path, **kw):
        caught.append(fig)
        return real(fig, path, **kw)

    monkeypatch.setattr(sweep_figures, "save_figure", keep)
    keys = ("branch.diameter_m", "tether.length_m")
    assert sweep_figures.plot_heatmaps(_rows(), keys, tmp_path / "h.png") is not None
    return caught[0]


def test_heatmap_axes_titles_and_colour_bars(heatmap_figure) -> None:
    maps = [ax for ax in heatmap_figure.axes if ax.images]
    bars = [ax for ax in heatmap_figure.axes if not ax.images]
    assert len(maps) == 2 and len(bars) == 2
    for ax in maps:
        assert ax.get_xlabel() == "branch diameter [m]"
        assert ax.get_ylabel() == "tether length [m]"
        assert "_" not in ax.get_title()
    success, energy = (b.get_ylabel() for b in bars)
    assert "higher is better" in success and "lower is better" in energy
    # the better end on top of both bars: success rises upwards, energy falls upwards
    lo, hi = bars[0].get_ylim()
    assert lo < hi
    lo, hi = bars[1].get_ylim()
    assert lo > hi
    # and the better end is the bright one on both maps
    s_img, e_img = (ax.images[0] for ax in maps)
    assert relative_luminance(s_img.cmap(s_img.norm(1.0))) > 0.5  # full success: bright
    assert relative_luminance(e_img.cmap(e_img.norm(900.0))) > 0.5  # least energy: bright


def test_heatmap_cell_text_contrasts_with_its_cell(heatmap_figure) -> None:
    checked = 0
    for ax in (a for a in heatmap_figure.axes if a.images):
        img = ax.images[0]
        data = img.get_array()
        for t in ax.texts:
            j, i = (round(c) for c in t.get_position())
            v = data[i, j]
            bg = (0.85, 0.85, 0.85) if np.ma.is_masked(v) else img.cmap(img.norm(v))
            fg = (1, 1, 1) if t.get_color() == "white" else (0, 0, 0)
            assert t.get_color() in ("white", "black")
            assert contrast_ratio(bg, fg) >= 4.5, (t.get_text(), bg, t.get_color())
            checked += 1
    assert checked == 8  # 2 x 2 cells on each map
    texts = {t.get_text(): t.get_color() for ax in heatmap_figure.axes for t in ax.texts}
    assert texts["0.00"] == "white"  # no success: the darkest purple
    assert texts["1.00"] == "black"  # full success: yellow
    assert texts["invalid"] == "black"  # the grey of a cell without an ok trial
    assert texts["900"] == "black"  # least energy: yellow
