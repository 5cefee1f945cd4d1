"""The swing animation: the frames' data (bat at the ball at the nominal hit), the GIF, the CLI."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from PIL import Image

import arms
import dynshape as ds
from dynshape.cli import main
from dynshape.experiments.frames import swing_frames
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import HittingPlan, plan_hit
from dynshape.report.animation import draw_frame, frame_order, save_animation

NOISE = GaussianWhiteNoise(np.full(3, 16.0), period=1e-4)


@pytest.fixture(scope="module")
def shaped() -> HittingPlan:
    return plan_hit(arms.reference(), arms.TARGET, arms.HIT_VELOCITY)


@pytest.fixture(scope="module")
def frames(shaped):
    # 40-ms frames: a dozen frames, enough to check, quick to draw
    return swing_frames(arms.reference(), shaped, noise=NOISE, trials=4, seed=0, frame_period=0.04)


def test_the_bat_meets_the_ball_at_the_nominal_hit(frames, shaped):
    arm = arms.reference()
    h = frames.hit_frame
    assert frames.t[h] == pytest.approx(shaped.swing_duration, abs=1e-12)
    tip = frames.joints[h, -1]
    assert np.linalg.norm(tip - shaped.target) < 1e-4  # the noise-free coast reaches the ball
    np.testing.assert_allclose(frames.joints[:, 0], 0.0, atol=1e-12)  # the base stays put
    np.testing.assert_allclose(frames.joints[0], arm.joint_positions(shaped.q[0]), atol=1e-9)
    # the bat is bat_width long, centred on the task point, across the hitting direction
    length = np.linalg.norm(frames.bat[:, 1] - frames.bat[:, 0], axis=1)
    np.testing.assert_allclose(length, 0.024, rtol=1e-12)
    np.testing.assert_allclose(frames.bat.mean(axis=1), frames.joints[:, -1], atol=1e-12)
    face = frames.bat[h, 1] - frames.bat[h, 0]
    assert abs(face @ arms.HIT_VELOCITY) < 1e-6
    # u_max and the noise direction are unit axes; at the shaped hit both lie along the velocity
    np.testing.assert_allclose(np.linalg.norm(frames.u_max, axis=1), 1.0, atol=1e-12)
    assert abs(frames.u_max[h, 0]) > 0.999 and abs(frames.noise_direction[h, 0]) > 0.99
    assert frames.ghosts == 4 and frames.ghost_joints.shape == (4, frames.frames, 4, 2)
    assert frames.ghost_hit.dtype == bool
    assert np.any(np.abs(frames.ghost_joints[:, -1] - frames.joints[-1]) > 1e-6)  # noise moved them


def test_gif_plays_every_frame_and_holds_the_hit(frames, tmp_path):
    path = save_animation(frames, tmp_path / "swing.gif", fps=10, dpi=40)
    order = frame_order(frames, fps=10)
    assert order.count(frames.hit_frame) > 1 and order[-1] == frames.frames - 1
    with Image.open(path) as gif:
        assert gif.n_frames >= frames.frames  # Pillow may merge identical held frames
        assert gif.size == (360, 180)
    assert path.stat().st_size < 5e6
    with pytest.raises(ds.OutputError, match=r"\.gif"):
        save_animation(frames, tmp_path / "swing.avi")


def test_the_gif_gets_the_umask_mode_and_leaves_no_temporary_file(frames, tmp_path):
    old = os.umask(0o022)
    try:
        path = save_animation(frames, tmp_path / "swing.gif", fps=10, dpi=40)
    finally:
        os.umask(old)
    assert path.stat().st_mode & 0o777 == 0o644  # not tempfile's 0600
    assert [p.name for p in tmp_path.iterdir()] == ["swing.gif"]


def test_a_frame_draws_the_scene(frames):
    fig = draw_frame(frames, frames.hit_frame, dpi=40)
    whole, near = fig.axes[:2]
    assert "nominal hit" in fig._suptitle.get_text()
    assert len(whole.patches) == len(near.patches) == 1
    assert near.patches[0].get_radius() == pytest.approx(0.005)
    labels = [t.get_text() for t in near.get_legend().get_texts()]
    assert labels == ["end-point path", "bat", "u_max", "noise direction"]
    assert any("ghosts:" in t.get_text() and "/4 hit" in t.get_text() for t in fig.texts)


def test_cli_animate(shaped, tmp_path, capsys):
    plan = shaped.save(tmp_path / "plan.npz")
    out = tmp_path / "swing.gif"
    argv = ["animate", str(plan), "--noise-variance", "16", "--trials", "2", "--frame-period", "0.05",
            "--out", str(out), "--json"]
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["ghosts"] == 2 and payload["bytes"] == out.stat().st_size > 0
    assert main(["animate", str(plan), "--trials", "2", "--out", str(tmp_path / "x.gif")]) == 2
    assert "--trials needs --noise-variance" in capsys.readouterr().err
    assert main(["animate", str(plan), "--out", str(tmp_path / "x.avi")]) == 2
    assert "--out must end in .gif" in capsys.readouterr().err


def test_drawn_in_a_forked_process_it_equals_the_one_drawn_here(frames, tmp_path):
    from dynshape.report.animation import start_animation

    here = save_animation(frames, tmp_path / "here.gif", fps=10, dpi=40)
    job = start_animation(frames, tmp_path / "there.gif", fps=10, dpi=40)
    job.wait()
    assert (tmp_path / "there.gif").read_bytes() == here.read_bytes()


def test_a_drawing_failure_is_raised_by_wait_and_cancel_stops_it(frames, tmp_path, monkeypatch):
    import time

    import dynshape.report.animation as anim

    def broken(*args, **kwargs):
        raise ds.OutputError("disk full (planted)")

    monkeypatch.setattr(anim, "save_animation", broken)  # the fork inherits the patched module
    job = anim.start_animation(frames, tmp_path / "a.gif")
    with pytest.raises(ds.OutputError, match=r"cannot write the animation: disk full \(planted\)"):
        job.wait()
    monkeypatch.setattr(anim, "save_animation", lambda *a, **k: time.sleep(60))
    job = anim.start_animation(frames, tmp_path / "b.gif")
    start = time.perf_counter()
    job.cancel()
    assert time.perf_counter() - start < 10
    job.wait()  # nothing left to wait for
    start = time.perf_counter()
    with pytest.raises(RuntimeError, match="figures failed"):
        with anim.start_animation(frames, tmp_path / "c.gif"):  # leaving by an exception cancels
            raise RuntimeError("figures failed")
    assert time.perf_counter() - start < 10
    with anim.start_animation(None, tmp_path / "d.gif"):  # no frames: nothing drawn
        pass
    assert not (tmp_path / "d.gif").exists()


def test_progress_counts_each_frame_drawn_once(frames, tmp_path):
    calls = []
    save_animation(frames, tmp_path / "swing.gif", fps=10, dpi=40, progress=lambda *c: calls.append(c))
    assert calls == [(i, frames.frames) for i in range(1, frames.frames + 1)]  # a held moment counts once


def test_cli_animate_shows_the_frames_drawn_on_a_terminal(shaped, tmp_path):
    """On a terminal (a pty of 100 columns) the command draws a bar of the frames; in a pipe, nothing."""
    import fcntl
    import pty
    import struct
    import subprocess
    import sys
    import termios
    from pathlib import Path

    plan = shaped.save(tmp_path / "plan.npz")
    argv = [sys.executable, "-m", "dynshape.cli", "animate", str(plan), "--frame-period", "0.05", "--out"]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    proc = subprocess.Popen([*argv, str(tmp_path / "a.gif")], stdout=subprocess.DEVNULL, stderr=slave,
                            env=env)
    os.close(slave)
    seen = b""
    while True:
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the pty closed: the command ended
            break
        if not chunk:
            break
        seen += chunk
    os.close(master)
    assert proc.wait(timeout=120) == 0
    text = seen.decode(errors="replace")
    frames = swing_frames(arms.reference(), shaped, frame_period=0.05).frames
    assert "drawing: 100%" in text and f"{frames}/{frames}" in text and "frames/s" in text, text
    piped = subprocess.run([*argv, str(tmp_path / "b.gif")], capture_output=True, text=True, env=env)
    assert piped.returncode == 0 and piped.stderr == ""
