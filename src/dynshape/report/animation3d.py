"""The 3-D swing's scene (:class:`~dynshape.experiments.frames.SwingFrames` with d = 3), for
:mod:`dynshape.report.animation`.

Two panels. Left, the whole arm in 3-D (``mpl_toolkits.mplot3d``), equal aspect, seen from a fixed
camera across the hitting direction (u_t points to the right, the camera a little behind the arm's
side of the ball and above it): the arm as a polyline through its joint origins with its shadow on
the floor of the box, the paddle as a filled square, the ball as a marker (not to scale: at the
arm's scale a 10-mm ball is a pixel or two), the end-point path, u_max and the noise direction
through the task point, the ghosts faint. Right, the close-up at the ball to scale, as a 2-D
orthographic projection onto the vertical plane that holds the hitting direction, in mm from the
ball's centre: the paddle, whose normal is u_t at the hit, is seen edge-on meeting the ball, like the
planar bat; a 3-D close-up would need a perspective the eye cannot read at that scale. What the
side view hides (an offset across u_t) shows as the ghost's colour, green hit or red miss.

This module draws and computes nothing beyond the view's projection.
"""

from __future__ import annotations

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon
from matplotlib.ticker import MaxNLocator
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from dynshape.experiments.frames import SwingFrames
from dynshape.report import _swing_palette as palette

__all__ = ["scene_3d", "side_basis"]


def side_basis(direction: np.ndarray) -> np.ndarray:
    """The close-up's axes (2, 3): the horizontal along ``direction`` (3,) and up (world z).

    For a hitting direction within about 8° of vertical, the first axis is world x instead (made
    orthogonal to the second, ``direction`` itself).
    """
    d = np.asarray(direction, dtype=float)
    horizontal = np.array([d[0], d[1], 0.0])
    if np.linalg.norm(horizontal) < 0.15 * np.linalg.norm(d):
        up = d / np.linalg.norm(d)
        first = np.array([1.0, 0.0, 0.0]) - up[0] * up
        return np.stack([first / np.linalg.norm(first), up])
    return np.stack([horizontal / np.linalg.norm(horizontal), np.array([0.0, 0.0, 1.0])])


def _camera(direction: np.ndarray) -> tuple[float, float]:
    """(elevation, azimuth) in [deg] of a camera across ``direction``, u_t pointing to the right."""
    ux, uy = float(direction[0]), float(direction[1])
    if np.hypot(ux, uy) < 0.15:
        return 20.0, -60.0
    return 20.0, float(np.rad2deg(np.arctan2(-ux, uy))) - 25.0


class _Whole:
    """The 3-D panel's artists; :meth:`show` moves them to frame ``i``."""

    def __init__(self, ax, frames: SwingFrames) -> None:
        self.f, self.ax = frames, ax
        pts = np.concatenate([frames.joints.reshape(-1, 3), frames.ghost_joints.reshape(-1, 3),
                              frames.target[None]])
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        centre, half = (lo + hi) / 2, 0.55 * float(np.max(hi - lo)) + 0.02
        for axis, c in zip("xyz", centre):
            getattr(ax, f"set_{axis}lim")(c - half, c + half)
        self.floor, self.len = centre[2] - half, 0.22 * half
        ax.set_box_aspect((1, 1, 1), zoom=1.2)
        ax.view_init(*_camera(frames.direction))
        g = frames.ghosts
        faint = {"colors": palette.GHOST, "zorder": 1}
        self.ghost_arms = Line3DCollection(np.zeros((g, 2, 3)), lw=1, alpha=0.25, **faint)
        self.ghost_paths = Line3DCollection(np.zeros((g, 2, 3)), lw=0.8, alpha=0.4, **faint)
        self.ghost_bats = Poly3DCollection(np.zeros((g, 4, 3)), facecolors=palette.GHOST, edgecolors="none",
                                           alpha=0.35, zorder=2)
        for c in (self.ghost_arms, self.ghost_paths, self.ghost_bats):
            ax.add_collection3d(c)
        self.shadow = ax.plot([], [], [], "-", color="0.82", lw=3, solid_capstyle="round", zorder=0)[0]
        self.path = ax.plot([], [], [], "-", color="0.35", lw=1.2, zorder=2)[0]
        self.arm = ax.plot([], [], [], "o-", color=palette.ARM, lw=3, ms=4, zorder=4)[0]
        self.bat = Poly3DCollection(np.zeros((1, 4, 3)), facecolors=palette.BAT, edgecolors="#a04000",
                                    linewidths=1.0, zorder=5)
        ax.add_collection3d(self.bat)
        ax.plot(*frames.target[:, None], "o", color="0.3", mec="white", mew=0.8, ms=8, zorder=8)
        self.u_max = ax.plot([], [], [], "-", color=palette.UMAX, lw=1.5, zorder=7)[0]
        self.noise = ax.plot([], [], [], "--", color=palette.NOISE, lw=1.5, zorder=7)[0] \
            if frames.noise_direction is not None else None
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
            axis.set_pane_color((0.96, 0.96, 0.96, 1.0))
        ax.tick_params(labelsize=6, pad=0)
        for axis in "xyz":
            getattr(ax, f"set_{axis}label")(f"{axis} [m]", fontsize=7, labelpad=-4)

    def show(self, i: int) -> None:
        f = self.f
        if f.ghosts:
            colours = _ghost_colours(f, i)
            self.ghost_arms.set_segments(list(f.ghost_joints[:, i]))
            self.ghost_paths.set_segments(list(f.ghost_joints[:, : i + 1, -1]) if i else
                                          list(np.repeat(f.ghost_joints[:, :1, -1], 2, axis=1)))
            self.ghost_bats.set_verts(list(f.ghost_bat[:, i]))
            for c in (self.ghost_arms, self.ghost_paths):
                c.set_color(colours)
            self.ghost_bats.set_facecolor(colours)
        joints = f.joints[i]
        self.shadow.set_data_3d(joints[:, 0], joints[:, 1], np.full(len(joints), self.floor))
        self.path.set_data_3d(*f.joints[: i + 1, -1].T)
        self.arm.set_data_3d(*joints.T)
        self.bat.set_verts([f.bat[i]])
        tip = joints[-1]
        self.u_max.set_data_3d(*np.array([tip - self.len * f.u_max[i], tip + self.len * f.u_max[i]]).T)
        if self.noise is not None and f.noise_direction is not None:
            d = f.noise_direction[i]
            self.noise.set_data_3d(*np.array([tip - self.len * d, tip + self.len * d]).T)


class _Near:
    """The close-up: the side view of the ball (see the module's docstring), in mm from its centre."""

    def __init__(self, ax, frames: SwingFrames) -> None:
        self.f, self.ax = frames, ax
        self.basis = side_basis(frames.direction)
        zoom = 1e3 * max(0.03, 8 * frames.ball_radius)
        self.len = 0.4 * zoom
        ax.set_xlim(-zoom, zoom)
        ax.set_ylim(-zoom, zoom)
        ax.set_aspect("equal")
        ax.add_patch(Circle((0.0, 0.0), 1e3 * frames.ball_radius, color="0.3", zorder=3))
        g = frames.ghosts
        faint = {"colors": palette.GHOST, "zorder": 1}
        self.ghost_arms = LineCollection(np.zeros((g, 2, 2)), lw=1, alpha=0.25, **faint)
        self.ghost_paths = LineCollection(np.zeros((g, 2, 2)), lw=0.8, alpha=0.4, **faint)
        self.ghost_bats = PolyCollection(np.zeros((g, 4, 2)), facecolors=palette.GHOST,
                                         edgecolors=palette.GHOST, lw=1.2, alpha=0.3, zorder=2)
        for c in (self.ghost_arms, self.ghost_paths, self.ghost_bats):
            ax.add_collection(c)
        self.path = ax.plot([], [], "-", color="0.35", lw=1.2, zorder=2, label="end-point path")[0]
        self.arm = ax.plot([], [], "o-", color=palette.ARM, lw=3, ms=5, zorder=4)[0]
        self.bat = Polygon(np.zeros((4, 2)), closed=True, facecolor=palette.BAT, edgecolor=palette.BAT, lw=3,
                           zorder=5, label="paddle")
        ax.add_patch(self.bat)
        self.u_max = ax.plot([], [], "-", color=palette.UMAX, lw=1.5, zorder=6, label="u_max")[0]
        self.noise = None
        if frames.noise_direction is not None:
            self.noise = ax.plot([], [], "--", color=palette.NOISE, lw=1.5, zorder=6,
                                 label="noise direction")[0]
        upright = self.basis[1, 2] == 1.0  # else the hitting direction is about vertical (see side_basis)
        across = "x, across the hitting direction [mm]"
        ax.set_xlabel("along the hitting direction [mm]" if upright else across, fontsize=8)
        ax.set_ylabel("up [mm]" if upright else "along the hitting direction [mm]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(loc="lower left", fontsize=7, framealpha=0.85)

    def _xy(self, points: np.ndarray) -> np.ndarray:
        """World points (..., 3) [m] -> the side view's coordinates (..., 2) [mm] from the ball."""
        return 1e3 * (points - self.f.target) @ self.basis.T

    def show(self, i: int) -> None:
        f = self.f
        if f.ghosts:
            colours = _ghost_colours(f, i)
            self.ghost_arms.set_segments(list(self._xy(f.ghost_joints[:, i])))
            self.ghost_paths.set_segments(list(self._xy(f.ghost_joints[:, : i + 1, -1])) if i else
                                          list(self._xy(np.repeat(f.ghost_joints[:, :1, -1], 2, axis=1))))
            self.ghost_bats.set_verts(list(self._xy(f.ghost_bat[:, i])))
            for c in (self.ghost_arms, self.ghost_paths, self.ghost_bats):
                c.set_color(colours)
        self.path.set_data(*self._xy(f.joints[: i + 1, -1]).T)
        self.arm.set_data(*self._xy(f.joints[i]).T)
        self.bat.set_xy(self._xy(f.bat[i]))
        tip = self._xy(f.joints[i, -1])
        for line, d in ((self.u_max, f.u_max), (self.noise, f.noise_direction)):
            if line is not None and d is not None:
                v = self.basis @ d[i]  # the axis projected: shorter where it leaves the view's plane
                line.set_data(*np.array([tip - self.len * v, tip + self.len * v]).T)


def _ghost_colours(frames: SwingFrames, i: int) -> list[str]:
    if i < frames.hit_frame:
        return [palette.GHOST] * frames.ghosts
    return [palette.HIT if h else palette.MISS for h in frames.ghost_hit]


def scene_3d(frames: SwingFrames, fig: Figure):
    """Lay out the two panels on ``fig`` (cleared); returns ``update(i)`` that shows frame ``i``
    (the title and the note, the caller's, are not touched)."""
    fig.clear()
    grid = fig.add_gridspec(1, 2, width_ratios=[1.25, 1], left=0.0, right=0.97, bottom=0.15, top=0.87,
                            wspace=0.12)
    whole = fig.add_subplot(grid[0], projection="3d", computed_zorder=False)
    near = fig.add_subplot(grid[1])
    panels = [_Whole(whole, frames), _Near(near, frames)]
    whole.set_title("whole arm (ball not to scale)", fontsize=10)
    near.set_title("at the ball, from the side", fontsize=10)

    def update(i: int) -> None:
        for p in panels:
            p.show(i)

    return update
