"""What an animation of a swing shows, computed ahead of drawing: :func:`swing_frames`.

The swing is what the experiment sends (:meth:`~dynshape.planning.result.HittingPlan.coasting`:
the held torques up to the nominal hit, then nothing for a coasting window). The arm drawn is the
noise-free rollout of it through the simulator; optional ghosts are noisy trials of the same
nominal (:func:`~dynshape.simulation.monte_carlo.monte_carlo`), each judged hit or miss by
:func:`~dynshape.experiments.experiment.ensemble_outcome`. Everything is subsampled to the frame period.
:func:`dynshape.report.animation.save_animation` draws the result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis import BatBall, bat_and_ball, bat_frames, predict_errors
from dynshape.analysis.controllability import singular_directions_along
from dynshape.errors import InvalidInputError
from dynshape.experiments.experiment import ensemble_outcome
from dynshape.model import Arm
from dynshape.noise import GaussianWhiteNoise
from dynshape.planning.result import HittingPlan
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.validation import as_count, as_positive

__all__ = ["DEFAULT_FRAME_PERIOD", "SwingFrames", "swing_frames"]

Array = NDArray[np.float64]
#: Time between two frames of the swing in [s].
DEFAULT_FRAME_PERIOD = 0.005


@dataclass(frozen=True)
class SwingFrames:
    """F frames of a planar swing, G ghosts, n joints.

    Attributes
    ----------
    name
        The plan's name.
    t
        Frame times (F,) [s], from the plan's start.
    joints
        Joint origins then the task point of the noise-free swing (F, n + 1, 2) [m].
    bat
        The bat's two ends (F, 2, 2) [m]: the task point -/+ half the bat width along the face.
    u_max, noise_direction
        Unit axes at the task point (F, 2); ``noise_direction`` is ``None`` without noise.
    ghost_joints, ghost_bat
        The ghosts' arms (G, F, n + 1, 2) and bats (G, F, 2, 2) [m]; G may be 0.
    ghost_hit
        Whether each ghost hit the ball (G,).
    target, ball_radius
        Ball centre (2,) and radius [m].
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
    hit_frame: int
    noise_label: str = ""

    def __post_init__(self) -> None:
        f, p = self.joints.shape[0], self.joints.shape[1]
        g = self.ghost_hit.shape[0]
        want = {"t": (f,), "joints": (f, p, 2), "bat": (f, 2, 2), "u_max": (f, 2),
                "ghost_joints": (g, f, p, 2), "ghost_bat": (g, f, 2, 2), "target": (2,)}
        if self.noise_direction is not None:
            want["noise_direction"] = (f, 2)
        for name, shape in want.items():
            if getattr(self, name).shape != shape:
                raise InvalidInputError(f"`{name}` must have shape {shape}, got {getattr(self, name).shape}")
        if not 0 <= self.hit_frame < f:
            raise InvalidInputError(f"`hit_frame` must index one of the {f} frames, got {self.hit_frame}")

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
    noise: GaussianWhiteNoise | None = None,
    trials: int = 0,
    seed: int = 0,
    frame_period: float = DEFAULT_FRAME_PERIOD,
    engine: str = "numba",
) -> SwingFrames:
    """The frames of ``plan``'s swing (the nominal hit, then coasting) on the planar ``arm``.

    Parameters
    ----------
    arm
        The robot, with two task axes (the bat-and-ball experiment is planar).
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
    """
    if arm.m != 2:
        raise InvalidInputError(f"a swing is animated in the plane: the arm needs 2 task axes, has {arm.m}")
    if tuple(plan.joint_names) != arm.joint_names:
        raise InvalidInputError(f"the plan is for joints {list(plan.joint_names)}; the arm has "
                                f"{list(arm.joint_names)}")
    trials = as_count("trials", trials, minimum=0)
    if trials and noise is None:
        raise InvalidInputError("ghost trials need a noise model (`noise`)")
    every = max(1, round(as_positive("frame_period", frame_period) / plan.control_period))
    geo = geometry if geometry is not None else bat_and_ball(arm, plan.q[plan.hit_index], plan.hit_velocity,
                                                             target=plan.target)
    nominal = plan.coasting()
    k, h = nominal.t.size, plan.hit_index
    pick = np.unique(np.concatenate([np.arange(0, k, every), [h, k - 1]]))  # start, hit, end
    clean = monte_carlo(arm, nominal, None, trials=1, seed=seed, engine=engine, progress=False)
    q = clean.q[0, pick]
    joints, bat = _pose(arm, geo, q)
    u_max = singular_directions_along(arm, q).u_max
    direction = None
    if noise is not None:
        direction = predict_errors(arm, nominal, noise).noise_direction[pick]
    g, n = trials, arm.n
    ghost_joints, ghost_bat = np.empty((g, pick.size, n + 1, 2)), np.empty((g, pick.size, 2, 2))
    ghost_hit = np.zeros(g, dtype=bool)
    if g:
        ens = monte_carlo(arm, nominal, noise, trials=g, seed=seed, engine=engine, progress=False)
        ghost_hit = ensemble_outcome(arm, geo, ens).hit
        for i in range(g):
            ghost_joints[i], ghost_bat[i] = _pose(arm, geo, ens.q[i, pick])
    label = ""
    if noise is not None:
        label = f"noise variance {_values(noise.variance)} N² m² every {1e3 * noise.period:g} ms"
    return SwingFrames(name=plan.name, t=nominal.t[pick] - nominal.t[0], joints=joints, bat=bat, u_max=u_max,
                       noise_direction=direction, ghost_joints=ghost_joints, ghost_bat=ghost_bat,
                       ghost_hit=ghost_hit, target=np.asarray(geo.target, dtype=float),
                       ball_radius=geo.ball_radius, hit_frame=int(np.searchsorted(pick, h)),
                       noise_label=label)


def _pose(arm: Arm, geometry: BatBall, q: Array) -> tuple[Array, Array]:
    """Joint origins and task point (F, n + 1, 2), bat ends (F, 2, 2) at configurations q (F, n)."""
    joints = np.array([arm.joint_positions(row) for row in q])
    _, face = bat_frames(arm, geometry, q)
    tip = joints[:, -1]
    half = 0.5 * geometry.bat_width * face
    return joints, np.stack([tip - half, tip + half], axis=1)


def _values(v: Array) -> str:
    return f"{v[0]:g}" if np.allclose(v, v[0]) else "(" + ", ".join(f"{x:g}" for x in v) + ")"
