"""The bat and the ball in the MuJoCo plant: the "real robot" of the hitting experiment.

:func:`add_bat_and_ball` completes a plant ``MjSpec`` (see :mod:`dynshape.simulation.plant`) with

- the bat: a thin box rigid on the body that carries the task site, its front face through the
  task point and its normal along ``geometry.normal_local`` (the hitting direction at the hitting
  configuration), ``bat_width`` wide along ``geometry.axis_local``; planar: 30 mm out of the task
  plane (irrelevant to a planar hit); 3-D: the square paddle, ``bat_width`` along the second in-face
  axis ``geometry.side_local`` too;
- the ball: a free sphere of ``geometry.ball_radius``, gravity compensated (the paper's ball rests
  on a table in the horizontal plane; a 3-D ball hangs still until it is hit). A ball at rest has
  its centre at the target; a moving ball (``geometry.ball_velocity``) starts, at the swing's start
  t = 0, at ``target - ball_velocity * hit_time`` with that velocity (the plant's initial state, the
  keyframe :data:`SCENE_START`), so it flies through the target at ``geometry.hit_time`` as the fast
  evaluator's ``ball(t)`` does (docs/design.md §8). Planar: out of the task plane the ball sits at
  world coordinate 0 and moves in the task plane.

Contact is frictionless (``condim=1``) with a stiff, critically damped reference (time constant
``contact_timeconst``, at least twice the plant timestep as MuJoCo requires), so the ball leaves
along the contact normal as in the fast evaluator's impulse model. The arm's links carry no geometry
(:func:`dynshape.simulation.plant.build_spec` strips it), so the bat-ball pair is the only contact.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from dynshape.analysis.bat import BatBall
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.simulation import mujoco_engine
from dynshape.simulation.plant import TASK_SITE
from dynshape.validation import as_positive

__all__ = ["BALL_BODY", "BALL_GEOM", "BAT_GEOM", "SCENE_START", "add_bat_and_ball", "ball_velocity"]

#: The keyframe that holds the scene's initial state (the moving ball's velocity); the MuJoCo
#: engine starts every trial from it (:class:`~dynshape.simulation.mujoco_engine.MujocoEngine`).
SCENE_START = mujoco_engine.SCENE_START
BALL_BODY = "ball"
BALL_GEOM = "ball"
BAT_GEOM = "bat"
Array = NDArray[np.float64]
_BAT_HEIGHT = 0.03  # out-of-plane extent of the bat plate [m]; irrelevant to a planar hit


def add_bat_and_ball(
    spec: mujoco.MjSpec,
    arm: Arm,
    geometry: BatBall,
    *,
    ball_mass: float = 0.002,
    contact_timeconst: float = 0.002,
) -> mujoco.MjSpec:
    """Add the bat and the ball of ``geometry`` to ``spec`` (modified in place and returned).

    ``ball_mass`` in [kg] (default 2 g), ``contact_timeconst`` in [s] (MuJoCo ``solref``).
    """
    if geometry.dim != arm.m:
        raise InvalidInputError(f"the geometry has {geometry.dim} task coordinates, the arm has {arm.m}")
    mass = as_positive("ball_mass", ball_mass)
    tc = as_positive("contact_timeconst", contact_timeconst)
    site = spec.site(TASK_SITE)
    if site is None:
        raise InvalidInputError(f"the spec has no site '{TASK_SITE}'; build it with plant.build_spec")
    body = site.parent
    site_rot = np.empty(9)
    mujoco.mju_quat2Mat(site_rot, np.asarray(site.quat, dtype=float))
    site_rot = site_rot.reshape(3, 3)
    normal = site_rot @ geometry.normal_local
    along = site_rot @ geometry.axis_local
    axes = np.column_stack([normal, along, np.cross(normal, along)])
    height = geometry.bat_width if geometry.dim == 3 else _BAT_HEIGHT
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, axes.ravel())
    solref = np.array([tc, 1.0])
    bat = body.add_geom(
        name=BAT_GEOM,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[geometry.bat_thickness / 2, geometry.bat_width / 2, height / 2],
        pos=np.asarray(site.pos, dtype=float) - normal * geometry.bat_thickness / 2,
        quat=quat,
        mass=0.0,
    )
    bat.condim = 1
    bat.solref = solref
    # Where is the ball out of the task plane? At the task point's height at the hitting pose.
    centre = np.zeros(3)
    centre[list(arm.task_axes)] = geometry.ball_at(0.0)
    ball = spec.worldbody.add_body(name=BALL_BODY, pos=centre, gravcomp=1.0)
    ball.add_freejoint(name=f"{BALL_BODY}_free")
    if geometry.moving:  # the ball's initial velocity: the arm's joints first, then the free joint's 6
        velocity = np.zeros(3)
        velocity[list(arm.task_axes)] = geometry.ball_velocity
        spec.add_key(name=SCENE_START, qvel=np.r_[np.zeros(arm.n), velocity, np.zeros(3)])
    r = geometry.ball_radius
    ball_geom = ball.add_geom(
        name=BALL_GEOM, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0], mass=mass
    )
    ball_geom.condim = 1
    ball_geom.solref = solref
    return spec


def ball_velocity(arm: Arm, scene_state: Array) -> Array:
    """The ball's linear velocity (..., m) [m/s] in task coordinates from a scene state (..., 13)
    (an :class:`~dynshape.simulation.ensemble.Ensemble`'s ``scene_state``: the free joint's 7 qpos,
    then its 6 qvel, linear first)."""
    state = np.asarray(scene_state, dtype=float)
    if state.shape[-1] != 13:
        raise InvalidInputError(f"a ball's scene state has 13 values (7 qpos, 6 qvel), got {state.shape[-1]}")
    return state[..., 7:10][..., list(arm.task_axes)]
