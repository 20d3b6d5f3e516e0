"""Figures of a sweep's table: heat maps, training time per design, Pareto front.

- ``sweep_heatmaps.png``: success rate and energy per perch over the two most-varied keys
  (mean over seeds and over every other key; more than ``MAX_CELLS`` distinct values on an
  axis, as random sampling gives, are binned), the axes in words and units
  (:data:`~tetherperch.report.style.CONFIG_LABELS`), the better end of both colour maps
  yellow and on top, each cell's text black or white as its colour asks;
- ``sweep_train_time.png``: the training wall time of each design point (train stage only);
- ``sweep_pareto.png``: energy per perch against success (the twin's when it ran), one dot
  per design point, the non-dominated ones joined: less energy and more success are better.

``--format pdf`` or ``svg`` gives the same names with that suffix. The aggregation is pure
(:func:`cell_means`, :func:`point_means`, :func:`pareto_mask`); the plotting only draws it.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from tetherperch.io import save_figure
from tetherperch.report.style import config_label, text_colour
from tetherperch.sweep.spec import SweepSpec

__all__ = [
    "MAX_CELLS",
    "axis_cells",
    "cell_means",
    "most_varied",
    "pareto_mask",
    "plot_all",
    "point_means",
]

MAX_CELLS = 8
Row = dict[str, Any]
_ONE = "_one"  # the y key of a sweep that varies one key: a single row of cells


def _num(v: Any) -> float:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else math.nan


def most_varied(rows: list[Row], keys: tuple[str, ...]) -> list[str]:
    """The varied keys with more than one value, most distinct values first (ties: file order)."""
    counts = [(len({r.get(k) for r in rows}), -i, k) for i, k in enumerate(keys)]
    return [k for n, _, k in sorted(counts, reverse=True) if n > 1]


def axis_cells(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cell labels (M,) and each value's cell index (N,): the distinct values, or, past
    ``MAX_CELLS`` of them, equal-width bins labelled by their centres."""
    uniq = np.unique(values)
    if uniq.size <= MAX_CELLS:
        return uniq, np.searchsorted(uniq, values)
    edges = np.linspace(uniq[0], uniq[-1], MAX_CELLS + 1)
    idx = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, MAX_CELLS - 1)
    return 0.5 * (edges[:-1] + edges[1:]), idx


def cell_means(
    rows: list[Row], kx: str, ky: str, metric: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mean of ``metric`` per (ky, kx) cell over the ``ok`` rows.

    Returns:
        x labels (X,), y labels (Y,), means (Y, X) (nan: no ok row; inf: every row inf),
        and the count of ok rows per cell (Y, X).
    """
    x = np.array([_num(r.get(kx)) for r in rows])
    y = np.array([_num(r.get(ky)) for r in rows])
    xs, xi = axis_cells(x)
    ys, yi = axis_cells(y)
    total = np.zeros((ys.size, xs.size))
    n = np.zeros_like(total)
    inf = np.zeros_like(total)
    ok = np.zeros_like(total)
    for r, i, j in zip(rows, yi, xi, strict=True):
        if r.get("status") != "ok":
            continue
        ok[i, j] += 1
        v = _num(r.get(metric))
        if math.isinf(v):
            inf[i, j] += 1
        elif math.isfinite(v):
            total[i, j] += v
            n[i, j] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, total / n, np.where(inf > 0, np.inf, np.nan))
    return xs, ys, mean, ok


def point_means(rows: list[Row], metric: str) -> dict[int, float]:
    """Mean of ``metric`` over the seeds of each design point (ok rows with a finite value;
    inf when every value is inf)."""
    acc: dict[int, list[float]] = {}
    for r in rows:
        if r.get("status") == "ok":
            acc.setdefault(int(r["point"]), []).append(_num(r.get(metric)))
    out = {}
    for p, vals in acc.items():
        v = np.array(vals)
        fin = v[np.isfinite(v)]
        out[p] = float(fin.mean()) if fin.size else (math.inf if np.isinf(v).any() else math.nan)
    return out


def pareto_mask(success: np.ndarray, energy: np.ndarray) -> np.ndarray:
    """True where no other point has success >= and energy <=, one of them strictly (N,)."""
    s, e = np.asarray(success, float), np.asarray(energy, float)
    ge = (s[None, :] >= s[:, None]) & (e[None, :] <= e[:, None])
    strict = (s[None, :] > s[:, None]) | (e[None, :] < e[:, None])
    return ~np.any(ge & strict, axis=1)


#: The two heat maps: metric, title, colour bar label, log scale. Both colour maps put the
#: better end (more success, less energy) at the bright yellow end and at the bar's top.
_PANELS = (
    (
        "success_rate",
        "success rate (mean over seeds and other keys)",
        "success rate [0-1]; higher is better (yellow, top)",
        False,
    ),
    (
        "energy_per_perch_j",
        "energy per perch [J] (attempt energy / success)",
        "energy per perch [J], log; lower is better (yellow, top)",
        True,
    ),
)


def _cell_text(v: float, ok: float, log: bool) -> str:
    if ok == 0:
        return "invalid"
    if math.isinf(v):
        return "no perch"
    return "n/a" if math.isnan(v) else f"{v:.0f}" if log else f"{v:.2f}"


def _heatmap(ax, fig, xs, ys, mean, ok, kx, ky, panel) -> None:
    from matplotlib.colors import LogNorm
    from matplotlib.ticker import FuncFormatter

    _, title, bar_label, log = panel
    shown = np.where(np.isfinite(mean), mean, np.nan)
    fin = shown[np.isfinite(shown)]
    norm = LogNorm(fin.min(), fin.max()) if log and fin.size and fin.min() > 0 else None
    im = ax.imshow(
        np.ma.masked_invalid(shown),
        origin="lower",
        aspect="auto",
        cmap="viridis_r" if log else "viridis",  # yellow: low energy, high success
        norm=norm,
    )
    if not log:
        im.set_clim(0.0, 1.0)
    empty = 0.85  # grey behind cells with no value
    ax.set_facecolor(str(empty))
    for i in range(ys.size):
        for j in range(xs.size):
            v = mean[i, j]
            rgba = im.cmap(im.norm(v)) if math.isfinite(v) else (empty, empty, empty)
            ax.text(
                j,
                i,
                _cell_text(v, ok[i, j], log),
                ha="center",
                va="center",
                fontsize=7,
                color=text_colour(rgba),
            )
    ax.set_xticks(range(xs.size), [f"{v:.3g}" for v in xs])
    ax.set_xlabel(config_label(kx))
    if ky == _ONE:
        ax.set_yticks([])
    else:
        ax.set_yticks(range(ys.size), [f"{v:.3g}" for v in ys])
        ax.set_ylabel(config_label(ky))
    ax.set_title(title, fontsize=9)
    bar = fig.colorbar(im, ax=ax, shrink=0.85)
    bar.set_label(bar_label, fontsize=8)
    if log:
        bar.ax.invert_yaxis()  # the better end (less energy) on top, as on the success bar
        joules = FuncFormatter(lambda v, _: f"{v:.0f}")
        bar.ax.yaxis.set_major_formatter(joules)
        bar.ax.yaxis.set_minor_formatter(joules)


def plot_heatmaps(rows: list[Row], keys: tuple[str, ...], path: Path) -> Path | None:
    """Success rate and energy per perch over the two most-varied keys (None: < 1 varied key)."""
    from matplotlib.figure import Figure

    varied = most_varied(rows, keys)
    if not varied:
        return None
    kx = varied[0]
    ky = varied[1] if len(varied) > 1 else None
    rows_ = rows if ky else [{**r, _ONE: 0.0} for r in rows]
    ky = ky or _ONE
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    for k, panel in enumerate(_PANELS):
        xs, ys, mean, ok = cell_means(rows_, kx, ky, panel[0])
        _heatmap(fig.add_subplot(1, 2, k + 1), fig, xs, ys, mean, ok, kx, ky, panel)
    save_figure(fig, path, dpi=120)
    return path


def _point_labels(rows: list[Row], keys: tuple[str, ...]) -> dict[int, str]:
    out: dict[int, str] = {}
    for r in rows:
        out.setdefault(
            int(r["point"]), "\n".join(f"{k.split('.')[-1]}={_num(r.get(k)):.3g}" for k in keys)
        )
    return out


def plot_train_time(rows: list[Row], keys: tuple[str, ...], path: Path) -> Path | None:
    """Training wall time per design point, mean over seeds (None: no trial trained)."""
    from matplotlib.figure import Figure

    t = {p: v for p, v in point_means(rows, "train_wall_s").items() if math.isfinite(v)}
    if not t:
        return None
    labels = _point_labels(rows, keys)
    pts = sorted(t)
    fig = Figure(figsize=(max(6.0, 0.6 * len(pts)), 4.2), layout="constrained")
    ax = fig.add_subplot()
    ax.bar(range(len(pts)), [t[p] / 60 for p in pts], color="C0")
    ax.set_xticks(range(len(pts)), [labels[p] for p in pts], fontsize=6)
    ax.set_ylabel("training wall time [min]")
    ax.set_title("training time per design (mean over seeds)", fontsize=9)
    save_figure(fig, path, dpi=120)
    return path


def plot_pareto(rows: list[Row], keys: tuple[str, ...], path: Path) -> Path | None:
    """Energy per perch vs success per design point, with the Pareto front (None: no point
    with a finite energy per perch)."""
    from matplotlib.figure import Figure

    has_twin = any(_num(r.get("twin_success_rate")) >= 0 for r in rows)
    s_key = "twin_success_rate" if has_twin else "success_rate"
    s, e = point_means(rows, s_key), point_means(rows, "energy_per_perch_j")
    pts = [p for p in sorted(s) if math.isfinite(s[p]) and math.isfinite(e.get(p, math.nan))]
    if not pts:
        return None
    sv, ev = np.array([s[p] for p in pts]), np.array([e[p] for p in pts])
    front = pareto_mask(sv, ev)
    labels = _point_labels(rows, keys)
    fig = Figure(figsize=(6.8, 4.6), layout="constrained")
    ax = fig.add_subplot()
    ax.scatter(sv[~front], ev[~front], color="0.6", s=18, label="dominated")
    order = np.argsort(sv[front])
    ax.plot(sv[front][order], ev[front][order], "o-", color="C3", ms=5, label="Pareto front")
    for p, x, y in zip(np.array(pts)[front], sv[front], ev[front], strict=True):
        ax.annotate(
            labels[int(p)].replace("\n", ", "),
            (x, y),
            fontsize=6,
            xytext=(-4, 4),
            ha="right",
            textcoords="offset points",
        )
    ax.set_xlabel("twin success rate" if has_twin else "success rate (design x flip; no twin)")
    ax.set_ylabel("energy per perch [J]")
    ax.set_yscale("log")
    ax.set_title("energy per perch vs success, one dot per design", fontsize=9)
    ax.legend(fontsize=8)
    save_figure(fig, path, dpi=120)
    return path


def plot_all(rows: list[Row], spec: SweepSpec, out: Path, fmt: str = "png") -> list[Path]:
    """Every figure that the table has data for, as ``fmt`` files (png, pdf or svg); the
    paths written."""
    made = [
        plot_heatmaps(rows, spec.keys, out / f"sweep_heatmaps.{fmt}"),
        plot_train_time(rows, spec.keys, out / f"sweep_train_time.{fmt}"),
        plot_pareto(rows, spec.keys, out / f"sweep_pareto.{fmt}"),
    ]
    return [p for p in made if p is not None]
