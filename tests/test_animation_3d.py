"""The 3-D swing animation on the UR5: the paddle at the ball at the nominal hit, the GIF, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

import arms
from dynshape.cli import main
from dynshape.experiments.frames import swing_frames
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning import HittingPlan, plan_hit
from dynshape.report.animation import draw_frame, frame_order, save_animation
from dynshape.simulation.monte_carlo import monte_carlo

NOISE = GaussianWhiteNoise(np.full(6, 16.0), period=1e-4)
VELOCITY = 1.5 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2.0)


@pytest.fixture(scope="module")
def plan() -> HittingPlan:
    arm = arms.ur5()
    return plan_hit(arm, arm.position(np.array([0.0, -1.5, 2.0, -0.5, 0.0, 0.0])), VELOCITY)


@pytest.fixture(scope="module")
def frames(plan):
    # 40-ms frames: a dozen frames, enough to check, quick to draw
    return swing_frames(arms.ur5(), plan, noise=NOISE, trials=4, seed=0, frame_period=0.04)


def test_the_paddle_meets_the_ball_at_the_nominal_hit(frames, plan):
    arm = arms.ur5()
    h = frames.hit_frame
    assert frames.dim == 3 and frames.t[h] == pytest.approx(plan.swing_duration, abs=1e-12)
    tip = frames.joints[h, -1]
    # The arm drawn is the noise-free rollout of the held torques: it ends ~7 um from the planned
    # hit (the planner's own check is 1e-13 m), and agrees with MuJoCo's replay of it to 1e-6 m.
    assert np.linalg.norm(tip - plan.target) < 2e-5
    replay = monte_carlo(arm, plan.coasting(), None, trials=1, engine="mujoco", progress=False)
    np.testing.assert_allclose(tip, arm.position(replay.q[0, plan.hit_index]), atol=1e-6)
    np.testing.assert_allclose(frames.joints[0], arm.joint_origins(plan.q[0]), atol=1e-9)
    np.testing.assert_allclose(frames.joints[:, 0] - frames.joints[0, 0], 0.0, atol=1e-12)  # the base stays
    # the paddle: a 24-mm square centred on the task point, its normal u_t at the hit
    corners = frames.bat[h]
    edges = np.roll(corners, -1, axis=0) - corners
    np.testing.assert_allclose(np.linalg.norm(edges, axis=1), 0.024, rtol=1e-9)
    np.testing.assert_allclose(edges[:, None] @ np.roll(edges, -1, axis=0)[..., None], 0.0, atol=1e-12)
    np.testing.assert_allclose(corners.mean(axis=0), tip, atol=1e-12)
    normal = np.cross(edges[0], edges[1])
    normal /= np.linalg.norm(normal)
    assert abs(normal @ frames.direction) > 1 - 1e-6
    # the ball's centre, projected onto the paddle's plane, lies inside the square
    rel = frames.target - corners[0]
    assert abs(rel @ normal) < 2e-5
    a, b = rel @ edges[0] / 0.024**2, rel @ edges[3] / -(0.024**2)
    assert 0 < a < 1 and 0 < b < 1 and abs(a - 0.5) < 0.01 and abs(b - 0.5) < 0.01
    # u_max and the noise direction are unit 3-D axes; at the shaped hit u_max lies along the velocity
    np.testing.assert_allclose(np.linalg.norm(frames.u_max, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(frames.noise_direction, axis=1), 1.0, atol=1e-9)
    assert abs(frames.u_max[h] @ VELOCITY) / 1.5 > 0.999
    assert frames.ghosts == 4 and frames.ghost_joints.shape == (4, frames.frames, arm.n + 1, 3)
    assert frames.ghost_bat.shape == (4, frames.frames, 4, 3)
    assert np.any(np.abs(frames.ghost_joints[:, -1] - frames.joints[-1]) > 1e-6)  # noise moved them


def test_a_frame_draws_the_3d_scene(frames):
    fig = draw_frame(frames, frames.hit_frame, dpi=40)
    whole, near = fig.axes[:2]
    assert whole.name == "3d" and near.name == "rectilinear"
    assert "nominal hit" in fig._suptitle.get_text()
    assert near.patches[0].get_radius() == pytest.approx(5.0)  # the ball in mm, to scale
    labels = [t.get_text() for t in near.get_legend().get_texts()]
    assert labels == ["end-point path", "paddle", "u_max", "noise direction"]
    assert any("ghosts:" in t.get_text() and "/4 hit" in t.get_text() for t in fig.texts)


def test_3d_gif_plays_every_frame_and_holds_the_hit(frames, tmp_path):
    fps = 10
    path = save_animation(frames, tmp_path / "swing.gif", fps=fps, dpi=40)
    order = frame_order(frames, fps=fps)
    held = order.count(frames.hit_frame)
    assert held > 1
    with Image.open(path) as gif:
        assert gif.size == (400, 200)
        assert gif.n_frames == frames.frames  # one image per frame, the held ones shown longer
        gif.seek(frames.hit_frame)
        assert gif.info["duration"] == pytest.approx(held * 1000 / fps, abs=1)
        gif.seek(frames.hit_frame - 1)
        assert gif.info["duration"] == pytest.approx(1000 / fps, abs=1)
    assert path.stat().st_size < 5e6


def test_cli_animates_a_ur5_plan(plan, tmp_path, capsys):
    saved = plan.save(tmp_path / "plan.npz")
    out = tmp_path / "swing.gif"
    urdf = str(arms.example_robot_data_urdf(arms.UR5_URDF))
    argv = ["animate", str(saved), "--urdf", urdf, "--tip", "tool0", "--task-axes", "xyz",
            "--noise-variance", "16", "--trials", "2", "--frame-period", "0.05", "--out", str(out), "--json"]
    assert main(argv) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["ghosts"] == 2 and payload["bytes"] == out.stat().st_size > 0
    with Image.open(out) as gif:
        assert gif.n_frames == payload["frames"]
