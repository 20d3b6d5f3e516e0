"""Fig. 5's star: the kit's design point on its own wrap-count curve, the paper's measured
1.6 s beside it (report/design_figures.py, `tetherperch design --out`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tetherperch.config import load_scenario
from tetherperch.kit.design import design_summary
from tetherperch.physics import tether
from tetherperch.physics.design import PAPER_WRAP_TIME_S
from tetherperch.report import design_figures
from tetherperch.report.design_figures import kit_wrap_time
from tetherperch.report.design_outputs import design_results as produce


@pytest.fixture()
def fig5(monkeypatch, tmp_path):
    """A function: Scenario -> the Fig. 5 Figure that ``design --out`` draws for it."""
    caught = {}
    real = design_figures.save_figure

    def keep(fig, path, **kw):
        caught[path.name] = fig
        return real(fig, path, **kw)

    monkeypatch.setattr(design_figures, "save_figure", keep)
    # the reachable region is the other figure, and the slow one: not drawn here
    monkeypatch.setattr(tether, "reachable_region", lambda *a, **k: None)
    monkeypatch.setattr(design_figures, "plot_reachable_region", lambda *a, **k: None)

    def draw(sc):
        caught.clear()
        produce(sc, tmp_path)
        return caught["design_wrap_time_fig5.png"]

    return draw


def _line(fig, gid: str):
    (ax,) = fig.axes
    found = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
    return found[0] if found else None


def _curve_at(fig, n: int, x_mm: float) -> float:
    (ax,) = fig.axes
    (ln,) = [ln for ln in ax.get_lines() if ln.get_label() == f"n = {n}"]
    x, y = np.asarray(ln.get_xdata(), float), np.asarray(ln.get_ydata(), float)
    ok = np.isfinite(y)
    return float(np.interp(x_mm, x[ok], y[ok]))


def test_the_paper_star_is_the_kit_on_its_three_wrap_curve(fig5) -> None:
    sc = load_scenario("paper")
    fig = fig5(sc)
    star = _line(fig, "kit")
    x, y = float(star.get_xdata()[0]), float(star.get_ydata()[0])
    assert star.get_marker() == "*"
    # at the paper's branch (§V-A: r = 0.036 m, d = 72 mm) and its three wraps
    assert x == pytest.approx(sc.branch.diameter_m * 1e3) == pytest.approx(72.0)
    assert y == pytest.approx(design_summary(sc).wrap_time_s, rel=1e-3)
    assert y == pytest.approx(_curve_at(fig, sc.tether.wraps, x), rel=1e-9)
    assert abs(y - _curve_at(fig, 2, x)) > 0.1  # not on the n = 2 curve
    assert "n = 3" in star.get_label() and "72 mm" in star.get_label()
    # the paper's measurement is its own marker at its own numbers
    ref = _line(fig, "reference")
    assert (float(ref.get_xdata()[0]), float(ref.get_ydata()[0])) == pytest.approx(
        (72.0, PAPER_WRAP_TIME_S)
    )
    assert "1.6 s" in ref.get_label() and "3 wraps" in ref.get_label()


def test_another_kit_gets_its_star_on_its_curve(fig5) -> None:
    sc = load_scenario("paper", sets=["branch.diameter_m=0.05", "tether.wraps=2"])
    fig = fig5(sc)
    star = _line(fig, "kit")
    x, y = float(star.get_xdata()[0]), float(star.get_ydata()[0])
    assert x == pytest.approx(50.0)
    assert y == pytest.approx(design_summary(sc).wrap_time_s, rel=1e-3)
    assert y == pytest.approx(_curve_at(fig, 2, 50.0), rel=1e-9)
    assert star.get_label().startswith("this kit")  # --set made it another kit
    # the paper's measurement stays at the paper's branch
    assert float(_line(fig, "reference").get_xdata()[0]) == pytest.approx(72.0)


def test_kit_wrap_time_reads_the_curve() -> None:
    d = np.array([0.02, 0.04, 0.06])
    n = np.array([1, 2])
    t = np.array([[1.0, 2.0], [1.5, 3.0], [2.0, np.inf]])
    assert kit_wrap_time(d, n, t, 0.03, 1) == pytest.approx(1.25)
    assert kit_wrap_time(d, n, t, 0.04, 2) == pytest.approx(3.0)
    assert math.isnan(kit_wrap_time(d, n, t, 0.05, 2))  # past where two wraps complete
    assert math.isnan(kit_wrap_time(d, n, t, 0.03, 3))  # no such curve
    assert math.isnan(kit_wrap_time(d, n, t, 0.10, 1))  # outside the grid
