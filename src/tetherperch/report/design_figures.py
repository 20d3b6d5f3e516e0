"""Figures of the kit design (§III-A, Fig. 3, Fig. 5): geometry, wrap time, reachable region.

Each function takes computed results and a path and writes one figure (PNG, PDF or SVG, by
the path's suffix) with :class:`matplotlib.figure.Figure` (no pyplot state), so they are safe
in tests and threads.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from tetherperch.constants import STANDARD_GRAVITY_MPS2
from tetherperch.io import save_figure
from tetherperch.physics import tether, wrapping
from tetherperch.physics.tether import ReachableRegion

__all__ = ["kit_wrap_time", "plot_fig3_geometry", "plot_reachable_region", "plot_wrap_time"]


def _save(fig: Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)
    return path


def kit_wrap_time(
    diameters: np.ndarray, wraps: np.ndarray, times: np.ndarray, diameter_m: float, n: int
) -> float:
    """The wrap time of a kit read off the Fig. 5 curves: the ``n``-wrap curve at
    ``diameter_m`` (linear between grid diameters) [s]; nan where that curve is not drawn
    there (no such wrap count, outside the grid, or the wraps do not complete)."""
    j = np.flatnonzero(np.asarray(wraps) == n)
    if j.size == 0:
        return float("nan")
    t = np.asarray(times, dtype=float)[:, j[0]]
    drawn = np.isfinite(t)  # one run of diameters: thicker branches leave no rope to wrap
    d = np.asarray(diameters, dtype=float)[drawn]
    if d.size == 0 or not d.min() <= diameter_m <= d.max():
        return float("nan")
    return float(np.interp(diameter_m, d, t[drawn]))


def plot_wrap_time(
    diameters: np.ndarray,
    wraps: np.ndarray,
    times: np.ndarray,
    path: str | Path,
    *,
    title: str = "Wait from first contact to n wraps",
    reference: tuple[float, float, str] | None = None,
    kit: tuple[float, int, str] | None = None,
) -> Path:
    """Fig. 5: wrap time against branch diameter, one line per wrap count.

    Args:
        diameters: branch diameters, shape (n_d,) [m].
        wraps: wrap counts, shape (n_w,).
        times: wrap times, shape (n_d, n_w) [s]; inf (wraps do not complete) is not drawn.
        path: the figure to write (png, pdf or svg, from the suffix).
        title: figure title.
        reference: optional measured point (diameter [m], time [s], label), e.g. the paper's
            1.6 s for three wraps (§V-A); an open diamond.
        kit: optional design point (diameter [m], wraps, label): a star on the curve of that
            many wraps at that diameter (:func:`kit_wrap_time`), e.g. the paper's kit
            (§V-A: d = 72 mm, three wraps); its line has the gid ``"kit"``.

    Returns:
        The path written.
    """
    d = np.asarray(diameters, dtype=float)
    n = np.asarray(wraps, dtype=float)
    t = np.asarray(times, dtype=float)
    if t.shape != (d.size, n.size):
        raise ValueError(
            f"times has shape {t.shape}: expected (len(diameters), len(wraps)) = {(d.size, n.size)}"
        )
    fig = Figure(figsize=(6.8, 4.6), layout="constrained")
    ax = fig.add_subplot()
    for j, nw in enumerate(n):
        ax.plot(d * 1e3, np.where(np.isfinite(t[:, j]), t[:, j], np.nan), label=f"n = {nw:g}")
    if kit is not None:
        y = kit_wrap_time(d, n, t, kit[0], kit[1])
        if np.isfinite(y):
            ax.plot(kit[0] * 1e3, y, "k*", ms=13, label=kit[2], gid="kit", zorder=5)
    if reference is not None:
        ax.plot(
            reference[0] * 1e3,
            reference[1],
            "D",
            ms=7,
            mfc="none",
            mec="k",
            mew=1.5,
            label=reference[2],
            gid="reference",
            zorder=5,
        )
    ax.set_xlabel("branch diameter d [mm]")
    ax.set_ylabel("wrap time, first contact to n wraps [s]")
    ax.set_ylim(bottom=0.0)
    ax.set_title(title, fontsize=9, wrap=True)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_reachable_region(region: ReachableRegion, path: str | Path, max_panels: int = 4) -> Path:
    """The reachable region: one panel per wrap count over (diameter, tether length).

    Colour: the least contact speed that keeps the tether taut over the n wraps, where
    Eq. 2 and the capstan allow the design; grey: Eq. 2 fails (tether too short); red:
    the wraps do not hold the drone. Dashed: the Eq. 1 contact speed. A black line bounds
    the designs that wrap at the speed the region was computed with.

    Args:
        region: from :func:`tetherperch.physics.tether.reachable_region`.
        path: PNG to write.
        max_panels: at most this many wrap counts (evenly picked) are drawn.

    Returns:
        The path written.
    """
    n_w = region.wraps.size
    picks = np.unique(np.linspace(0, n_w - 1, min(n_w, max_panels)).round().astype(int))
    fig = Figure(figsize=(3.3 * picks.size + 1.2, 3.8), layout="constrained")
    axes = fig.subplots(1, picks.size, sharey=True, squeeze=False)[0]
    d_mm = region.diameters_m * 1e3
    L = region.tether_lengths_m
    ok = region.length_ok & region.holds
    finite = region.taut_speed_mps[ok & np.isfinite(region.taut_speed_mps)]
    vmin, vmax = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
    mesh = None
    for ax, k in zip(axes, picks, strict=True):
        sl = (slice(None), slice(None), k)
        ax.contourf(
            d_mm, L, (~region.length_ok[sl]).T.astype(float), levels=[0.5, 1.5], colors=["0.8"]
        )
        ax.contourf(
            d_mm,
            L,
            (region.length_ok[sl] & ~region.holds[sl]).T.astype(float),
            levels=[0.5, 1.5],
            colors=["#f4a6a6"],
        )
        speed = np.where(
            ok[sl] & np.isfinite(region.taut_speed_mps[sl]), region.taut_speed_mps[sl], np.nan
        )
        # rasterized: one image in a PDF or SVG, not a path per cell
        mesh = ax.pcolormesh(
            d_mm, L, speed.T, shading="nearest", vmin=vmin, vmax=vmax, cmap="viridis",
            rasterized=True,
        )  # fmt: skip
        eq1 = region.contact_speed_mps[sl]
        if np.isfinite(eq1).sum() > 3:
            cs = ax.contour(d_mm, L, eq1.T, colors="w", linestyles="--", linewidths=0.8)
            ax.clabel(cs, fontsize=7, fmt="%.1f")
        if region.reachable[sl].any() and not region.reachable[sl].all():
            ax.contour(
                d_mm,
                L,
                region.reachable[sl].T.astype(float),
                levels=[0.5],
                colors="k",
                linewidths=1.5,
            )
        share = region.reachable[sl].mean()
        ax.set_title(f"n = {region.wraps[k]:g} wraps; reachable {share:.0%}", fontsize=9)
        ax.set_xlabel("branch diameter d [mm]")
    axes[0].set_ylabel("tether length L [m]")
    if mesh is not None:
        fig.colorbar(mesh, ax=list(axes), label="taut-wrap contact speed [m/s]")
    fig.suptitle(
        "Reachable region: grey = Eq. 2 too short, red = slips (capstan), "
        "dashed = Eq. 1 speed [m/s]",
        fontsize=9,
    )
    return _save(fig, path)


def _draw_contact(ax, theta, length, d, fraction, *, colour, label, dims=True):
    """Fig. 3 at one contact angle: tether at first contact and over the top, true scale."""
    r = 0.5 * d
    geo = tether.contact_geometry(theta, length, d, fraction)
    l1, l2 = float(geo.l1_m), float(geo.l2_m)
    psi0 = float(wrapping.wrap_start_angle(theta))
    psi_top = 2.0 * np.pi + np.arctan(r / l2)
    # Weight path from first contact to over the top (involute of the branch).
    psi = np.linspace(psi0, psi_top, 200)
    ell = l1 - r * (psi - psi0)
    ax.plot(
        r * np.cos(psi) - ell * np.sin(psi),
        r * np.sin(psi) + ell * np.cos(psi),
        ls=":",
        color=colour,
        lw=1.2,
    )
    ax.plot(
        [geo.drone_y_m, geo.weight_y_m],
        [geo.drone_z_m, geo.weight_z_m],
        color=colour,
        lw=1.8,
        label=label,
    )
    ax.plot(geo.drone_y_m, geo.drone_z_m, "s", color=colour, ms=8)
    ax.plot(geo.weight_y_m, geo.weight_z_m, "o", color=colour, ms=8)
    # Over the top: wrapped arc from the contact point, then L2 tangent to the weight.
    arc = np.linspace(psi0, psi_top, 100)
    ax.plot(1.04 * r * np.cos(arc), 1.04 * r * np.sin(arc), color=colour, lw=3.0)
    ty, tz = r * np.cos(psi_top), r * np.sin(psi_top)
    ax.plot([ty, 0.0], [tz, float(geo.top_z_m)], color=colour, lw=1.8, ls="--")
    ax.plot(0.0, float(geo.top_z_m), "o", color=colour, ms=8, mfc="none", mew=2)
    if not dims:
        return geo
    cy, cz = float(geo.contact_y_m), float(geo.contact_z_m)
    wy, wz = float(geo.weight_y_m), float(geo.weight_z_m)
    txt = dict(fontsize=8, color=colour)
    ax.annotate(
        "L1", (0.5 * (cy + wy), 0.5 * (cz + wz)), xytext=(6, 6), textcoords="offset points", **txt
    )
    ax.annotate(
        "L - L1 (drone side)",
        (0.5 * (cy + float(geo.drone_y_m)), 0.5 * (cz + float(geo.drone_z_m))),
        xytext=(-8, -4),
        ha="right",
        textcoords="offset points",
        **txt,
    )
    ax.annotate(
        "L2",
        (0.5 * ty, 0.5 * (tz + float(geo.top_z_m))),
        xytext=(6, 0),
        textcoords="offset points",
        **txt,
    )
    # Heights of Eq. 1: below the axis at first contact, above it over the top.
    x_dim = wy + 0.08 * length
    ax.annotate("", (x_dim, wz), (x_dim, 0.0), arrowprops=dict(arrowstyle="<->", color="0.3"))
    ax.text(
        x_dim + 0.01 * length,
        0.5 * wz,
        "L1 sin θ + (d/2) cos θ",
        fontsize=8,
        color="0.3",
        va="center",
    )
    ax.annotate(
        "", (0.0, float(geo.top_z_m)), (0.0, 0.0), arrowprops=dict(arrowstyle="<->", color="0.3")
    )
    ax.text(
        -0.01 * length,
        0.6 * float(geo.top_z_m),
        "√(L2² + (d/2)²)",
        fontsize=8,
        color="0.3",
        va="center",
        ha="right",
    )
    ax.axhline(0.0, color="0.6", lw=0.6)
    ang = np.linspace(-0.5 * np.pi, -0.5 * np.pi - theta, 30)
    ax.plot(0.6 * r * np.cos(ang), 0.6 * r * np.sin(ang), color="k", lw=1)
    ax.plot([0.0, 0.0, cy], [-r, 0.0, cz], color="k", lw=0.8)
    mid = -0.5 * np.pi - 0.5 * theta
    ax.text(
        0.8 * r * np.cos(mid), 0.8 * r * np.sin(mid), "θ", fontsize=10, ha="center", va="center"
    )
    return geo


def plot_fig3_geometry(
    path: str | Path,
    *,
    tether_length_m: float = 1.6,
    diameter_m: float = 0.072,
    sketch_diameter_m: float = 0.3,
    sketch_theta_rad: float = 0.9,
    contact_fraction: float = tether.DEFAULT_CONTACT_FRACTION,
    wraps: float = 3,
    gravity_mps2: float = STANDARD_GRAVITY_MPS2,
) -> Path:
    """Fig. 3 as read in ``docs/geometry.md``: the two moments that Eq. 1 equates.

    Left: a sketch at a large diameter (true scale, so the terms are visible) and one
    contact angle. Right: the design itself at the optimal angle (0) and the paper's (pi/2),
    with the weight's path over ``wraps`` wraps at the least taut-wrap speed (ODE).

    Args:
        path: PNG to write.
        tether_length_m: L [m].
        diameter_m: the design's branch diameter [m] (right panel).
        sketch_diameter_m: the sketch's diameter [m] (left panel).
        sketch_theta_rad: the sketch's contact angle [rad].
        contact_fraction: share of L on the drone's side at first contact.
        wraps: wraps drawn in the right panel.
        gravity_mps2: g [m/s^2].

    Returns:
        The path written.
    """
    fig = Figure(figsize=(12.0, 6.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    for ax, d in ((left, sketch_diameter_m), (right, diameter_m)):
        t = np.linspace(0.0, 2.0 * np.pi, 200)
        ax.fill(0.5 * d * np.cos(t), 0.5 * d * np.sin(t), color="#8fbf7f", ec="#3b6b2b")
        ax.set_aspect("equal")
        ax.set_xlabel("y [m] (drone comes from -y)")
        ax.set_ylabel("z [m] (up)")
        ax.grid(alpha=0.25)
    _draw_contact(
        left,
        sketch_theta_rad,
        tether_length_m,
        sketch_diameter_m,
        contact_fraction,
        colour="C0",
        label=f"θ = {sketch_theta_rad:.2f} rad",
    )
    left.set_title(
        f"Eq. 1 terms (sketch: L = {tether_length_m:g} m, d = "
        f"{sketch_diameter_m:g} m). ■ drone, ● weight at first contact,\n"
        f"○ weight over the top, thick: wrapped rope, dotted: weight's path",
        fontsize=9,
    )
    left.legend(fontsize=8, loc="lower left")
    left.margins(0.06)
    r = 0.5 * diameter_m
    l1 = (1.0 - contact_fraction) * tether_length_m
    for theta, colour, name in (
        (0.0, "C1", "θ = 0 (Eq. 1 optimum)"),
        (0.5 * np.pi, "C2", "θ = π/2 (paper)"),
    ):
        _draw_contact(
            right,
            theta,
            tether_length_m,
            diameter_m,
            contact_fraction,
            colour=colour,
            label=name,
            dims=False,
        )
        speed = float(wrapping.taut_wrap_speed(r, l1, wraps, theta, gravity_mps2))
        tr = wrapping.wrap_trajectory(
            r, l1, speed * (1 + 1e-6), wraps, contact_angle_rad=theta, gravity_mps2=gravity_mps2
        )
        right.plot(
            tr.weight_y_m,
            tr.weight_z_m,
            color=colour,
            lw=0.8,
            alpha=0.8,
            label=f"  {wraps:g} wraps at {speed:.2f} m/s: {tr.wrap_time_s:.2f} s",
        )
    right.set_title(
        f"Design: L = {tether_length_m:g} m, d = {diameter_m:g} m; weight's "
        f"path over {wraps:g} wraps\n(gravity, least taut-wrap speed)",
        fontsize=9,
    )
    right.legend(fontsize=8, loc="lower left")
    return _save(fig, path)
