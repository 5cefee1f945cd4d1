"""Draw a swing (:class:`~dynshape.experiments.frames.SwingFrames`) as an animation: GIF or MP4.

Two panels: the whole arm, and a close-up of the ball. Each shows the arm and its bat, the ball,
the end-point path so far, u_max (blue) and the predicted noise direction (red) as axes through
the task point, and the ghosts (noisy trials) faint, coloured green (hit) or red (miss) from the
nominal hit on. The frames hold a moment at the nominal hit and at the end. A 3-D swing (d = 3) is
drawn by :mod:`dynshape.report.animation3d`: the whole arm in 3-D, the close-up as a side view.

This module draws and computes nothing: :func:`~dynshape.experiments.frames.swing_frames` does.
"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from dynshape.errors import InvalidInputError, OutputError
from dynshape.experiments.frames import SwingFrames
from dynshape.fileio import check_output_file, replace_with
from dynshape.report import _swing_palette as palette
from dynshape.validation import as_positive

__all__ = [
    "FORMATS",
    "HOLD",
    "MAX_FPS",
    "MAX_FRAMES",
    "AnimationJob",
    "animation_formats",
    "check_frame_count",
    "draw_frame",
    "frame_count",
    "frame_order",
    "save_animation",
    "start_animation",
]

#: File suffixes an animation can be written as, and the matplotlib writer of each.
FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}
_HIT, _MISS, _GHOST = palette.HIT, palette.MISS, palette.GHOST
_UMAX, _NOISE, _BAT, _ARM = palette.UMAX, palette.NOISE, palette.BAT, palette.ARM


def animation_formats() -> tuple[str, ...]:
    """The suffixes of :data:`FORMATS` whose writer is available here (``.gif`` always)."""
    return tuple(s for s, w in FORMATS.items() if animation.writers.is_available(w))


#: Most frames per second of an animation file (a GIF's frame delay is whole hundredths of a second).
MAX_FPS = 100.0
#: Most frames an animation may have, moments held included (issue 26: 10^8 frames had no cap).
MAX_FRAMES = 20_000
#: The moment held at the hit and at the end [s] (:func:`frame_order`).
HOLD = 0.6


def frame_count(samples: int, every: int, fps: float, hold: float = HOLD) -> int:
    """The frames of a swing of ``samples`` control periods drawn every ``every`` periods at ``fps``,
    the moments held included (about; as :func:`frame_order` counts them)."""
    return samples // max(1, every) + 3 + 2 * max(0, round(hold * fps))


def check_frame_count(count: int, *flags: str) -> None:
    """:class:`~dynshape.errors.InvalidInputError` naming ``flags`` if ``count`` frames exceed
    :data:`MAX_FRAMES`."""
    if count > MAX_FRAMES:
        raise InvalidInputError(f"the animation would have {count} frames, more than the {MAX_FRAMES} "
                                f"allowed; give a longer {' or a lower '.join(flags)}")


def frame_order(frames: SwingFrames, *, fps: float, hold: float = HOLD) -> list[int]:
    """Frame indices to play: every frame, the nominal hit and the last held ``hold`` [s] each."""
    extra = max(0, round(hold * fps))
    order = list(range(frames.frames))
    at = frames.hit_frame + 1
    return order[:at] + [frames.hit_frame] * extra + order[at:] + [frames.frames - 1] * extra


class _Panel:
    """The artists of one panel; :meth:`show` moves them to frame ``i``."""

    def __init__(self, ax, frames: SwingFrames, *, axis_length: float, arm: bool) -> None:
        self.f, self.ax, self.len = frames, ax, axis_length
        ax.add_patch(Circle(tuple(frames.target), frames.ball_radius, color="0.3", zorder=3))
        ax.set_aspect("equal")
        self.ghost_arms = [ax.plot([], [], "-", color=_GHOST, lw=1, alpha=0.25, zorder=1)[0]
                           for _ in range(frames.ghosts)] if arm else []
        self.ghost_bats = [ax.plot([], [], "-", color=_GHOST, lw=2, alpha=0.5, zorder=2)[0]
                           for _ in range(frames.ghosts)]
        self.ghost_paths = [ax.plot([], [], "-", color=_GHOST, lw=0.8, alpha=0.35, zorder=1)[0]
                            for _ in range(frames.ghosts)]
        self.path = ax.plot([], [], "-", color="0.35", lw=1.2, zorder=2, label="end-point path")[0]
        self.arm = ax.plot([], [], "o-", color=_ARM, lw=3, ms=5, zorder=4)[0] if arm else None
        self.bat = ax.plot([], [], "-", color=_BAT, lw=4, solid_capstyle="butt", zorder=5, label="bat")[0]
        self.u_max = ax.plot([], [], "-", color=_UMAX, lw=1.5, zorder=6, label="u_max")[0]
        self.noise = ax.plot([], [], "--", color=_NOISE, lw=1.5, zorder=6, label="noise direction")[0] \
            if frames.noise_direction is not None else None

    def show(self, i: int) -> None:
        f = self.f
        after = i >= f.hit_frame
        for g in range(f.ghosts):
            colour = (_HIT if f.ghost_hit[g] else _MISS) if after else _GHOST
            if self.ghost_arms:
                self.ghost_arms[g].set_data(*f.ghost_joints[g, i].T)
                self.ghost_arms[g].set_color(colour)
            self.ghost_bats[g].set_data(*f.ghost_bat[g, i].T)
            self.ghost_bats[g].set_color(colour)
            self.ghost_paths[g].set_data(*f.ghost_joints[g, : i + 1, -1].T)
            self.ghost_paths[g].set_color(colour)
        self.path.set_data(*f.joints[: i + 1, -1].T)
        if self.arm is not None:
            self.arm.set_data(*f.joints[i].T)
        self.bat.set_data(*f.bat[i].T)
        tip = f.joints[i, -1]
        self.u_max.set_data(*np.array([tip - self.len * f.u_max[i], tip + self.len * f.u_max[i]]).T)
        if self.noise is not None and f.noise_direction is not None:
            d = f.noise_direction[i]
            self.noise.set_data(*np.array([tip - self.len * d, tip + self.len * d]).T)


def _planar_panels(frames: SwingFrames, fig: Figure):
    fig.clear()
    whole, near = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1]})
    pts = np.concatenate([frames.joints.reshape(-1, 2), frames.ghost_joints.reshape(-1, 2),
                          frames.target[None]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, 0.55 * float(np.max(hi - lo)) + 0.02
    whole.set_xlim(centre[0] - half, centre[0] + half)
    whole.set_ylim(centre[1] - half, centre[1] + half)
    zoom = max(0.03, 8 * frames.ball_radius)
    near.set_xlim(frames.target[0] - zoom, frames.target[0] + zoom)
    near.set_ylim(frames.target[1] - zoom, frames.target[1] + zoom)
    panels = [_Panel(whole, frames, axis_length=0.25 * half, arm=True),
              _Panel(near, frames, axis_length=0.4 * zoom, arm=True)]
    whole.set_title("whole arm", fontsize=10)
    near.set_title("at the ball", fontsize=10)
    for ax in (whole, near):
        ax.set_xlabel("x [m]", fontsize=8)
        ax.tick_params(labelsize=7)
    whole.set_ylabel("y [m]", fontsize=8)
    near.legend(loc="lower left", fontsize=7, framealpha=0.85)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.16, top=0.86, wspace=0.25)

    def show(i: int) -> None:
        for p in panels:
            p.show(i)

    return show


def draw_frame(frames: SwingFrames, index: int, *, fig: Figure | None = None, dpi: float = 72) -> Figure:
    """Draw frame ``index`` of ``frames`` on ``fig`` (a new figure by default: 9 x 4.5 in planar,
    10 x 5 in for 3-D); returns it."""
    fig, update = _scene(frames, fig=fig, dpi=dpi)
    update(index)
    return fig


def _scene(frames: SwingFrames, *, fig: Figure | None, dpi: float):
    size = (9, 4.5) if frames.dim == 2 else (10, 5)
    fig = plt.figure(figsize=size, dpi=dpi) if fig is None else fig
    if frames.dim == 2:
        show = _planar_panels(frames, fig)
    else:
        from dynshape.report.animation3d import scene_3d

        show = scene_3d(frames, fig)
    title = fig.suptitle("", fontsize=10)
    note = fig.text(0.5, 0.01, "", ha="center", fontsize=9)
    hits = int(np.count_nonzero(frames.ghost_hit))
    t_hit = frames.t[frames.hit_frame]

    def update(i: int) -> None:
        show(i)
        phase = "nominal hit" if i == frames.hit_frame else ("coasting" if i > frames.hit_frame else "swing")
        title.set_text(f"'{frames.name}'  t = {frames.t[i]:.3f} s  ({phase}; hit at {t_hit:.3f} s)")
        parts = [frames.noise_label] if frames.noise_label else []
        if frames.ghosts:
            parts.append(f"ghosts: {hits}/{frames.ghosts} hit" if i >= frames.hit_frame
                         else f"{frames.ghosts} ghosts")
        note.set_text("  ·  ".join(parts))

    return fig, update


def save_animation(frames: SwingFrames, path: str | Path, *, fps: float = 20, dpi: float = 72,
                   progress: Callable[[int, int], None] | None = None) -> Path:
    """Write ``frames`` as an animation at ``path`` (``.gif``; ``.mp4`` when ffmpeg is present).

    At ``fps`` frames per second; with the default 5-ms frames, 20 fps is ten times slower than
    real time. ``progress(drawn, total)``, if given, is called after each frame drawn (a moment held
    counts once in a GIF). Written to a temporary sibling, then renamed over ``path``. A planar GIF is
    drawn by blitting: the axes, ticks and legend once, then only the moving artists on every frame (a
    moment held is one frame shown longer), which is about ten times faster than redrawing the
    figure per frame. A 3-D GIF redraws the figure per frame (a 3-D axes sorts its artists by depth
    as it draws, which blitting would skip).

    Raises
    ------
    OutputError
        If ``path`` cannot be written or its suffix has no writer here (the message lists those
        available).
    """
    fps = as_positive("fps", fps)
    if fps > MAX_FPS:
        raise InvalidInputError(f"`fps` must be at most {MAX_FPS:g}, got {fps:g}")
    check_frame_count(frames.frames + 2 * max(0, round(HOLD * fps)), "frame period", "fps")
    target = check_output_file(path)
    suffix = target.suffix.lower()
    if suffix not in animation_formats():
        raise OutputError(f"cannot write '{target}': an animation is written as "
                          f"{' or '.join(animation_formats())} here (.mp4 needs ffmpeg)")
    fig, update = _scene(frames, fig=None, dpi=dpi)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=suffix)
    os.close(fd)
    try:
        if suffix == ".gif":
            _save_gif(fig, update, frame_order(frames, fps=fps), Path(tmp), fps=fps,
                      blit=frames.dim == 2, progress=progress)
        else:
            writer = animation.FFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
            anim = animation.FuncAnimation(fig, update, frames=frame_order(frames, fps=fps), blit=False,
                                           cache_frame_data=False)
            done = None if progress is None else (lambda i, n: progress(i + 1, n))
            anim.save(tmp, writer=writer, dpi=dpi, progress_callback=done)
        replace_with(Path(tmp), target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return target


def _save_gif(fig: Figure, update, order: list[int], path: Path, *, fps: float, blit: bool,
              progress: Callable[[int, int], None] | None = None) -> None:
    """Draw the frames of ``order`` (runs of one index become one longer frame) into a GIF, blitting
    the moving artists over a background drawn once, or (``blit=False``) redrawing the figure;
    ``progress(drawn, total)`` after each frame drawn."""
    from PIL import Image  # matplotlib's own dependency

    canvas = fig.canvas
    moving = []
    if blit:
        moving = sorted((a for ax in fig.axes for a in (*ax.lines, *ax.patches)),
                        key=lambda a: a.get_zorder())
        moving += [a for a in fig.texts]  # the title and the note change too
        for artist in moving:
            artist.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
    images, durations = [], []
    step = 1000.0 / fps
    total = sum(1 for i, index in enumerate(order) if not (i and index == order[i - 1]))
    for i, index in enumerate(order):
        if i and index == order[i - 1]:
            durations[-1] += step
            continue
        update(index)
        if blit:
            canvas.restore_region(background)
            for artist in moving:
                fig.draw_artist(artist)
        else:
            canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3].copy()).convert("P", palette=Image.Palette.ADAPTIVE))
        durations.append(step)
        if progress is not None:
            progress(len(images), total)
    images[0].save(path, save_all=True, append_images=images[1:], duration=[round(d) for d in durations],
                   loop=0, disposal=1)


class AnimationJob:
    """An animation being written by :func:`start_animation`: :meth:`wait` for it (raising what writing
    it raised, as :class:`~dynshape.errors.OutputError`), or :meth:`cancel` it. As a context manager
    it waits on leaving the block normally and cancels on leaving it by an exception."""

    def __init__(self, process: multiprocessing.process.BaseProcess | None, reader: object | None) -> None:
        self._process, self._reader = process, reader

    def __enter__(self) -> AnimationJob:
        return self

    def __exit__(self, exc_type: object, *rest: object) -> None:
        try:
            if exc_type is None:
                self.wait()
        finally:
            self.cancel()

    def wait(self) -> None:
        """Block until the animation is written; raise :class:`~dynshape.errors.OutputError` if it failed."""
        if self._process is None:
            return
        self._process.join()
        code, self._process = self._process.exitcode, None
        if code != 0:
            message = self._reader.recv() if self._reader.poll() else f"the drawing process ended with {code}"
            raise OutputError(f"cannot write the animation: {message}")

    def cancel(self) -> None:
        """Stop the drawing process if it still runs (its temporary file goes with it)."""
        if self._process is not None:
            self._process.terminate()
            self._process.join()
            self._process = None


def start_animation(frames: SwingFrames | None, path: str | Path, *, fps: float = 20,
                    dpi: float = 72) -> AnimationJob:
    """:func:`save_animation` in a forked process, so that a report draws its figures meanwhile on the
    other core; where there is no second core or no ``fork``, it is drawn here before returning, and
    with ``frames`` None nothing is drawn.

    The path is checked here first. Call :meth:`AnimationJob.wait` before using the file, and
    :meth:`AnimationJob.cancel` on the way out of a failure (or use the job as a context manager).
    """
    from dynshape.cpus import available_threads

    if frames is None:
        return AnimationJob(None, None)
    check_output_file(path)
    if available_threads() < 2 or "fork" not in multiprocessing.get_all_start_methods():
        save_animation(frames, path, fps=fps, dpi=dpi)
        return AnimationJob(None, None)
    context = multiprocessing.get_context("fork")
    reader, writer = context.Pipe(duplex=False)
    process = context.Process(target=_draw_in_child, args=(frames, Path(path), fps, dpi, writer),
                              daemon=True, name="dynshape-animation")
    process.start()
    writer.close()
    return AnimationJob(process, reader)


def _draw_in_child(frames: SwingFrames, path: Path, fps: float, dpi: float, writer: object) -> None:
    """The forked process of :func:`start_animation`. It inherits the command's signal handlers: a
    SIGTERM (its parent cancelling) ends it at once, and Ctrl-C, which reaches the whole process
    group, is its parent's to report."""
    import signal

    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        save_animation(frames, path, fps=fps, dpi=dpi)
    except BaseException as exc:  # reported by the parent's wait()
        writer.send(str(exc) or type(exc).__name__)
        os._exit(1)
