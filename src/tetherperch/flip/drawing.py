"""Drawing the flip in the roll plane (y-z), for the env's frames and the paper's Fig. 7.

Two halves:

- geometry, pure numpy: where the drone's arms and rotor discs are (the silhouette of
  ``flip.checks``: arms rotor to rotor through the CoM, rotor discs seen edge-on
  ``rotor_plane_height_m`` above it), the roll bars of Fig. 7, the free tether from its
  tangent point on the branch to the attachment point, and the box that holds a drawing;
- matplotlib, imported inside the functions that draw (the flip layer loads without it):
  the branch, one figure turned into an RGB array, and :class:`FlipFrames`, the renderer of
  ``FlipEnv(render_mode="rgb_array" | "human")``.

``report.flip_figures`` (Fig. 7) draws with the same primitives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tetherperch.errors import UserError
from tetherperch.flip.dynamics import FlipParams, FlipState, attachment, body_axes, rope

__all__ = [
    "ARM_RGB",
    "FRAME_SIZE_PX",
    "ROTOR_RGB",
    "TETHER_RGB",
    "DroneShape",
    "FlipFrames",
    "add_branch",
    "bounds",
    "drone_segments",
    "figure_rgb",
    "require_display",
    "roll_bars",
    "tether_segments",
    "to_world",
    "view_half_m",
]

FRAME_SIZE_PX = (480, 480)  # (width, height) of an env frame
_DPI = 100
# Colours of the env frames, distinct from each other and from the text, so that a test
# (or a user's tracker) can find each part by its colour.
ARM_RGB = (0.10, 0.10, 0.45)
ROTOR_RGB = (0.85, 0.20, 0.10)
TETHER_RGB = (0.55, 0.35, 0.05)
_BRANCH_COLOR = "green"  # the paper's Fig. 7: "the green circle ... the target branch"


@dataclass(frozen=True)
class DroneShape:
    """The drone's outline in the roll plane (``flip.checks``' silhouette), in metres."""

    arm_span_m: float  # rotor centres at +-arm_span on body y
    rotor_radius_m: float
    rotor_height_m: float  # rotor discs above the CoM along body z
    hub_radius_m: float
    attach_offset_m: float  # tether point below the CoM along body z

    @classmethod
    def from_params(cls, p: FlipParams) -> DroneShape:
        """The shape the flip's checks use."""
        return cls(
            p.arm_span_m, p.rotor_radius_m, p.rotor_height_m, p.hub_radius_m, p.attach_offset_m
        )

    @property
    def reach_m(self) -> float:
        """The farthest drawn point from the CoM (a rotor disc's outer edge, or the hub)."""
        rotor = math.hypot(self.arm_span_m + self.rotor_radius_m, self.rotor_height_m)
        return max(rotor, self.hub_radius_m, self.attach_offset_m)


def to_world(pos_m: np.ndarray, roll_rad: np.ndarray, body_yz: np.ndarray) -> np.ndarray:
    """Body-frame points (K, 2) (body y, body z) of N drones in world (y, z): (N, K, 2).

    Body y is (cos a, sin a) and body z is (-sin a, cos a) (DESIGN.md, conventions).
    """
    pos = np.asarray(pos_m, dtype=float).reshape(-1, 2)
    c, s = body_axes(np.asarray(roll_rad, dtype=float).reshape(-1))
    by, bz = np.asarray(body_yz, dtype=float).T
    y = pos[:, :1] + c[:, None] * by - s[:, None] * bz
    z = pos[:, 1:] + s[:, None] * by + c[:, None] * bz
    return np.stack([y, z], axis=-1)


def roll_bars(pos_m: np.ndarray, roll_rad: np.ndarray, half_length_m: float) -> np.ndarray:
    """Fig. 7's bars: the roll of N drones as segments along body y (N, 2, 2)."""
    return to_world(pos_m, roll_rad, np.array([[-half_length_m, 0.0], [half_length_m, 0.0]]))


def drone_segments(shape: DroneShape, pos_m: np.ndarray, roll_rad: np.ndarray) -> np.ndarray:
    """The arms and the two rotor discs (edge-on) of N drones: (N, 3, 2, 2) segments,
    in the order arms, rotor on -body y, rotor on +body y."""
    a, r, h = shape.arm_span_m, shape.rotor_radius_m, shape.rotor_height_m
    body = np.array([[-a, 0.0], [a, 0.0], [-a - r, h], [-a + r, h], [a - r, h], [a + r, h]])
    return to_world(pos_m, roll_rad, body).reshape(-1, 3, 2, 2)


def tether_segments(params: FlipParams, state: FlipState) -> np.ndarray:
    """The free tether of each env, tangent point on the branch -> attachment point (N, 2, 2).

    The same straight line the checks test (``flip.checks``, ``dynamics.rope``).
    """
    c, s = body_axes(state.roll_rad)
    ay, az = attachment(state.pos_m[:, 0], state.pos_m[:, 1], c, s, params.attach_offset_m)
    _, _, line, gy, gz = rope(ay, az, state.tangent_angle_rad, params.branch_radius_m)
    attach = np.column_stack([ay, az])
    tangent = attach - line[:, None] * np.column_stack([gy, gz])
    return np.stack([tangent, attach], axis=1)


def view_half_m(params: FlipParams, rope_budget_m: float) -> float:
    """Half the side of a square view centred on the branch that holds the whole flip.

    The tether point stays within the free rope of the tangent point; the free length is
    ``budget + r psi`` and the flip ends at psi = 2 pi (``dynamics.rest_position``); a quarter
    turn more covers a drone that swings past its rest point.
    """
    r = params.branch_radius_m
    free = rope_budget_m + r * 2.5 * math.pi
    shape = DroneShape.from_params(params)
    return free + r + params.attach_offset_m + shape.reach_m


def bounds(points: np.ndarray, margin_m: float) -> tuple[float, float, float, float]:
    """(y_lo, y_hi, z_lo, z_hi) of the finite points (..., 2), widened by ``margin_m``."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    p = p[np.all(np.isfinite(p), axis=1)]
    lo, hi = p.min(axis=0) - margin_m, p.max(axis=0) + margin_m
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def add_branch(ax: Any, radius_m: float, **kwargs: Any) -> Any:
    """The branch as a green disc at the origin (Fig. 7); returns the patch."""
    from matplotlib.patches import Circle

    style = {"color": _BRANCH_COLOR, "alpha": 0.8, **kwargs}
    return ax.add_patch(Circle((0.0, 0.0), radius_m, **style))


def figure_rgb(fig: Any) -> np.ndarray:
    """Draw a matplotlib Figure on an Agg canvas: its pixels (H, W, 3) uint8."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return np.array(canvas.buffer_rgba())[..., :3]


def require_display() -> None:
    """Refuse ``render_mode="human"`` where matplotlib cannot open a window.

    Raises:
        UserError: matplotlib's backend here draws to files only (no display, or
            ``MPLBACKEND`` set to one).
    """
    import matplotlib
    from matplotlib.backends import BackendFilter, backend_registry

    backend = matplotlib.get_backend()  # resolves "auto": agg where no display is found
    if backend.lower() in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE):
        raise UserError(
            f"render_mode = 'human': matplotlib's backend here is {backend!r}, which cannot "
            f"open a window (no display found, or MPLBACKEND names a file backend); expected "
            f"a display, or render_mode='rgb_array' for frames"
        )


class FlipFrames:
    """One flip drawn frame by frame: the branch, the free tether, the drone (arms and rotor
    discs), the path of the CoM so far (dashed, as in Fig. 7) and the final point.

    One figure is kept and its artists moved, so a frame costs a redraw, not a new figure.
    The axes fill the figure, square, centred on the branch: pixel (col, row) is world
    ``y = y_lo + (col + 0.5) w``, ``z = z_hi - (row + 0.5) w`` with ``w`` = :attr:`metres_per_px`.

    Args:
        params: the flip's numbers (drone outline, branch, tether point).
        half_m: half the side of the view (:func:`view_half_m`).
        human: draw in a pyplot window (``require_display`` first) instead of off screen.
        size_px: (width, height) of a frame.
    """

    def __init__(
        self,
        params: FlipParams,
        half_m: float,
        human: bool = False,
        size_px: tuple[int, int] = FRAME_SIZE_PX,
    ) -> None:
        from matplotlib.collections import LineCollection

        self.params, self.shape, self.human = params, DroneShape.from_params(params), human
        figsize = (size_px[0] / _DPI, size_px[1] / _DPI)
        if human:
            import matplotlib.pyplot as plt

            self.fig = plt.figure("tetherperch/Flip-v0", figsize=figsize, dpi=_DPI)
        else:
            from matplotlib.figure import Figure

            self.fig = Figure(figsize=figsize, dpi=_DPI)
        ax = self.ax = self.fig.add_axes((0.0, 0.0, 1.0, 1.0))
        self.set_view(half_m)
        ax.set_axis_off()
        add_branch(ax, params.branch_radius_m)
        (self._trail,) = ax.plot([], [], ls="--", color="C0", lw=1.0)
        (self._target,) = ax.plot([], [], "x", color="0.4", ms=8)
        (self._tether,) = ax.plot([], [], color=TETHER_RGB, lw=1.5)
        self._drone = LineCollection(
            list(np.zeros((3, 2, 2))), colors=[ARM_RGB, ROTOR_RGB, ROTOR_RGB], linewidths=[4, 3, 3]
        )
        ax.add_collection(self._drone)
        self._text = ax.text(0.02, 0.98, "", transform=ax.transAxes, va="top", fontsize=9)

    def set_view(self, half_m: float) -> None:
        """Show the square of half side ``half_m`` centred on the branch."""
        self.half_m = float(half_m)
        self.ax.set_xlim(-self.half_m, self.half_m)
        self.ax.set_ylim(-self.half_m, self.half_m)

    @property
    def metres_per_px(self) -> float:
        """Width of one pixel in metres (the view is square)."""
        return 2.0 * self.half_m / (self.fig.get_figwidth() * _DPI)

    def draw(
        self, state: FlipState, trail_m: np.ndarray, target_m: np.ndarray, caption: str
    ) -> None:
        """Move the artists to env 0 of ``state``; ``trail_m`` (K, 2) the CoM so far."""
        drone = drone_segments(self.shape, state.pos_m[:1], state.roll_rad[:1])[0]
        self._drone.set_segments(list(drone))
        tether = tether_segments(self.params, state)[0]
        self._tether.set_data(tether[:, 0], tether[:, 1])
        self._trail.set_data(trail_m[:, 0], trail_m[:, 1])
        self._target.set_data([target_m[0]], [target_m[1]])
        self._text.set_text(caption)

    def rgb(self) -> np.ndarray:
        """The current frame (H, W, 3) uint8."""
        return figure_rgb(self.fig)

    def show(self, fps: float) -> None:
        """Draw the window and wait one frame's time (human mode)."""
        import matplotlib.pyplot as plt

        self.fig.canvas.draw_idle()
        plt.pause(1.0 / fps)

    def close(self) -> None:
        """Close the window (human mode); a frame renderer holds nothing else."""
        if self.human:
            import matplotlib.pyplot as plt

            plt.close(self.fig)
