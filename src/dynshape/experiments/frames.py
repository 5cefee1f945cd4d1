"""What an animation of a swing shows, computed ahead of drawing: :func:`swing_frames`.

The swing is what the experiment sends (:meth:`~dynshape.planning.result.HittingPlan.coasting`:
the held torques up to the nominal hit, then nothing for a coasting window). The arm drawn is the
noise-free rollout of it through the simulator; optional ghosts are noisy trials of the same
nominal (:func:`~dynshape.simulation.monte_carlo.monte_carlo`), each judged hit or miss by
:func:`~dynshape.experiments.experiment.ensemble_outcome`. Everything is subsampled to the frame period.
:func:`dynshape.report.animation.save_animation` draws the result.

Planar tasks (two task axes) give points in the task plane (d = 2) and the bat as its two ends;
3-D tasks (task axes x, y, z in any order) give points in world coordinates x, y, z (d = 3, so
that z is up for the drawing) and the bat as the four corners of the paddle's front face.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis import BatBall, bat_frames, plan_bat, predict_errors
from dynshape.analysis.controllability import singular_directions_along
from dynshape.control import Controller
from dynshape.errors import InvalidInputError
from dynshape.experiments.experiment import ensemble_outcome
from dynshape.model import Arm, ModelUncertainty
from dynshape.noise import GaussianWhiteNoise, NoiseModel
from dynshape.planning.result import HittingPlan
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.validation import as_count, as_positive

__all__ = ["DEFAULT_FRAME_PERIOD", "SwingFrames", "swing_frames"]

Array = NDArray[np.float64]
#: Time between two frames of the swing in [s].
DEFAULT_FRAME_PERIOD = 0.005


@dataclass(frozen=True)
class SwingFrames:
    """F frames of a swing, G ghosts, n joints, in d = 2 (planar) or 3 (3-D) coordinates.

    Planar: task-plane coordinates, the bat a segment (c = 2 ends). 3-D: world coordinates x, y, z
    (the task coordinates reordered if the task axes are not (0, 1, 2)), the bat the paddle's
    front face (c = 4 corners, in order round the square).

    Attributes
    ----------
    name
        The plan's name.
    t
        Frame times (F,) [s], from the plan's start.
    joints
        Joint origins then the task point of the noise-free swing (F, n + 1, d) [m].
    bat
        The bat's outline (F, c, d) [m]. Planar: its two ends, the task point -/+ half the bat width
        along the face. 3-D: the corners of the front face, the task point +/- half the paddle width
        along each in-face axis.
    u_max, noise_direction
        Unit axes at the task point (F, d); ``noise_direction`` is ``None`` without noise.
    ghost_joints, ghost_bat
        The ghosts' arms (G, F, n + 1, d) and bats (G, F, c, d) [m]; G may be 0.
    ghost_hit
        Whether each ghost hit the ball (G,).
    target, ball_radius
        Ball centre (d,) and radius [m].
    direction
        Desired hitting direction u_t (d,), unit.
    hit_frame
        Index of the frame at the nominal hitting time.
    noise_label
        Describes the noise of the ghosts and the noise direction ('' without noise).
    """

    name: str
    t: Array
    joints: Array
    bat: Array
    u_max: Array
    noise_direction: Array | None
    ghost_joints: Array
    ghost_bat: Array
    ghost_hit: NDArray[np.bool_]
    target: Array
    ball_radius: float
    direction: Array
    hit_frame: int
    noise_label: str = ""

    def __post_init__(self) -> None:
        if self.joints.ndim != 3 or self.joints.shape[2] not in (2, 3):
            raise InvalidInputError(f"`joints` must have shape (F, n + 1, 2 or 3), got {self.joints.shape}")
        f, p, d = self.joints.shape
        c = 2 if d == 2 else 4
        g = self.ghost_hit.shape[0]
        want = {"t": (f,), "joints": (f, p, d), "bat": (f, c, d), "u_max": (f, d),
                "ghost_joints": (g, f, p, d), "ghost_bat": (g, f, c, d), "target": (d,), "direction": (d,)}
        if self.noise_direction is not None:
            want["noise_direction"] = (f, d)
        for name, shape in want.items():
            if getattr(self, name).shape != shape:
                raise InvalidInputError(f"`{name}` must have shape {shape}, got {getattr(self, name).shape}")
        if not 0 <= self.hit_frame < f:
            raise InvalidInputError(f"`hit_frame` must index one of the {f} frames, got {self.hit_frame}")

    @property
    def dim(self) -> int:
        """d: 2 (planar, task-plane coordinates) or 3 (world coordinates)."""
        return int(self.joints.shape[2])

    @property
    def frames(self) -> int:
        """F."""
        return int(self.t.shape[0])

    @property
    def ghosts(self) -> int:
        """G."""
        return int(self.ghost_hit.shape[0])


def swing_frames(
    arm: Arm,
    plan: HittingPlan,
    *,
    geometry: BatBall | None = None,
    noise: NoiseModel | None = None,
    trials: int = 0,
    seed: int = 0,
    frame_period: float = DEFAULT_FRAME_PERIOD,
    engine: str = "numba",
    model_error: ModelUncertainty | None = None,
    controller: Controller | None = None,
) -> SwingFrames:
    """The frames of ``plan``'s swing (the nominal hit, then coasting) on ``arm``.

    Parameters
    ----------
    arm
        The robot, with two task axes (a planar swing) or the three axes x, y and z (a 3-D swing,
        the bat a square paddle).
    plan
        The plan to show.
    geometry
        Bat and ball (default: the bat facing the plan's hitting direction at its hitting pose, the
        10-mm ball at its target, as in the study).
    noise
        Torque noise of the ghosts and of the predicted noise direction (:func:`predict_errors`).
    trials
        Number of ghosts (noisy trials), needs ``noise``.
    seed
        Seed of the ghosts' noise.
    frame_period
        Time between frames [s]; rounded to whole control periods. The first sample, the hitting
        sample and the last are frames too.
    engine
        Rollout engine of the simulator.
    model_error
        A :class:`~dynshape.model.ModelUncertainty`: each ghost its own plant (docs/design.md §8).
    controller
        The :class:`~dynshape.control.Controller` the ghosts run and the predicted noise direction
        assumes (default ``None``: open loop); the noise-free swing drawn is the plan's own.
    """
    if arm.m not in (2, 3) or (arm.m == 3 and sorted(arm.task_axes) != [0, 1, 2]):
        raise InvalidInputError(f"a swing is animated in the plane (2 task axes) or in space (the task axes "
                                f"x, y and z); the arm has task axes {arm.task_axes}")
    if tuple(plan.joint_names) != arm.joint_names:
        raise InvalidInputError(f"the plan is for joints {list(plan.joint_names)}; the arm has "
                                f"{list(arm.joint_names)}")
    trials = as_count("trials", trials, minimum=0)
    if trials and noise is None:
        raise InvalidInputError("ghost trials need a noise model (`noise`)")
    every = max(1, round(as_positive("frame_period", frame_period) / plan.control_period))
    geo = geometry if geometry is not None else plan_bat(arm, plan.q[plan.hit_index], plan.hit_velocity,
                                                         plan.target)
    if geo.dim != arm.m:
        raise InvalidInputError(f"the geometry has {geo.dim} task coordinates, the arm has {arm.m}")
    nominal = plan.coasting()
    k, h = nominal.t.size, plan.hit_index
    pick = np.unique(np.concatenate([np.arange(0, k, every), [h, k - 1]]))  # start, hit, end
    clean = monte_carlo(arm, nominal, None, trials=1, seed=seed, engine=engine, progress=False)
    q = clean.q[0, pick]
    out = _Coordinates(arm)
    joints, bat = _pose(arm, geo, q)
    u_max = out(singular_directions_along(arm, q).u_max)
    direction = None
    if noise is not None:
        errors = predict_errors(arm, nominal, noise, controller=controller)
        direction = out(errors.noise_direction[pick])
    g, n, d, c = trials, arm.n, arm.m, 2 if arm.m == 2 else 4
    ghost_joints, ghost_bat = np.empty((g, pick.size, n + 1, d)), np.empty((g, pick.size, c, d))
    ghost_hit = np.zeros(g, dtype=bool)
    if g:
        ens = monte_carlo(arm, nominal, noise, trials=g, seed=seed, engine=engine, progress=False,
                          model_error=model_error, controller=controller)
        ghost_hit = ensemble_outcome(arm, geo, ens).hit
        for i in range(g):
            ghost_joints[i], ghost_bat[i] = _pose(arm, geo, ens.q[i, pick])
    label = ""
    if noise is not None:
        label = (f"noise variance {_values(noise.variance)} N² m² every {1e3 * noise.period:g} ms"
                 if isinstance(noise, GaussianWhiteNoise) and noise.per_motor_relative is None
                 else noise.summary())
        if model_error is not None and g:
            label += f", model error {model_error.spec()}"
        if controller is not None and not controller.is_open_loop:
            label += f", {controller.describe()}"
    return SwingFrames(name=plan.name, t=nominal.t[pick] - nominal.t[0], joints=joints, bat=bat, u_max=u_max,
                       noise_direction=direction, ghost_joints=ghost_joints, ghost_bat=ghost_bat,
                       ghost_hit=ghost_hit, target=out(np.asarray(geo.target, dtype=float)),
                       ball_radius=geo.ball_radius, direction=out(np.asarray(geo.direction, dtype=float)),
                       hit_frame=int(np.searchsorted(pick, h)), noise_label=label)


class _Coordinates:
    """Task coordinates (..., m) to the frames' coordinates: unchanged in the plane, world x, y, z in 3-D."""

    def __init__(self, arm: Arm) -> None:
        self.axes = list(arm.task_axes) if arm.m == 3 else None

    def __call__(self, x: Array) -> Array:
        if self.axes is None:
            return np.asarray(x, dtype=float)
        world = np.empty_like(np.asarray(x, dtype=float))
        world[..., self.axes] = x
        return world


def _pose(arm: Arm, geometry: BatBall, q: Array) -> tuple[Array, Array]:
    """Joint origins and task point (F, n + 1, d), bat outline (F, c, d) at configurations q (F, n).

    Planar: the bat's two ends. 3-D: the paddle's front-face corners, in the paddle frame
    (face, side = normal x face) of :func:`bat_frames`, computed in task coordinates as the hit
    evaluator does, then reordered to world coordinates.
    """
    joints = np.array([arm.joint_positions(row) for row in q])
    normal, face = bat_frames(arm, geometry, q)
    tip = joints[:, -1]
    half = 0.5 * geometry.bat_width
    if arm.m == 2:
        return joints, np.stack([tip - half * face, tip + half * face], axis=1)
    side = np.cross(normal, face)
    corners = np.stack([tip + half * (a * face + b * side) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))],
                       axis=1)
    out = _Coordinates(arm)
    return out(joints), out(corners)


def _values(v: Array) -> str:
    return f"{v[0]:g}" if np.allclose(v, v[0]) else "(" + ", ".join(f"{x:g}" for x in v) + ")"
