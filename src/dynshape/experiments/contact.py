"""MuJoCo's own verdict on a swing's trials, beside the fast evaluator's: the contact check.

:func:`mujoco_contact` rolls a plan's coasting trials through the MuJoCo plant with the bat and the
ball (:mod:`~dynshape.experiments.scene`) and judges them by the plant's physics
(:func:`mujoco_verdict`, the sound-hit rule of docs/design.md §8); :class:`ContactCheck` holds both
verdicts on the same trials.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis.bat import BatBall
from dynshape.analysis.hitting import BEHIND, HitOutcome
from dynshape.experiments.experiment import MonteCarloSettings, coasting_outcome
from dynshape.model import Arm
from dynshape.noise import NoiseModel
from dynshape.planning import HittingPlan
from dynshape.simulation.ensemble import Ensemble

__all__ = ["ContactCheck", "mujoco_contact", "mujoco_verdict"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ContactCheck:
    """The fast evaluator against MuJoCo's contact on the same trials of one trajectory.

    ``fast_hit``, ``mujoco_hit`` (B,) bool; ``fast_angle``, ``mujoco_angle`` (B,) ball directions
    [rad] from the desired one (NaN for a miss).
    """

    name: str
    fast_hit: NDArray[np.bool_]
    mujoco_hit: NDArray[np.bool_]
    fast_angle: Array
    mujoco_angle: Array

    @property
    def agreement(self) -> float:
        """Share of trials with the same verdict."""
        return float(np.mean(self.fast_hit == self.mujoco_hit))

    def summary(self) -> dict[str, object]:
        both = self.fast_hit & self.mujoco_hit
        diff = np.rad2deg(np.abs(self.fast_angle[both] - self.mujoco_angle[both]))
        return {
            "trials": int(self.fast_hit.size),
            "agreement": self.agreement,
            "fast_hits": int(self.fast_hit.sum()),
            "mujoco_hits": int(self.mujoco_hit.sum()),
            "fast_only": int((self.fast_hit & ~self.mujoco_hit).sum()),
            "mujoco_only": int((~self.fast_hit & self.mujoco_hit).sum()),
            "direction_difference_deg": {
                "median": float(np.median(diff)) if diff.size else None,
                "max": float(diff.max()) if diff.size else None,
            },
        }



def mujoco_contact(arm: Arm, plan: HittingPlan, geometry: BatBall, fast: HitOutcome, noise: NoiseModel,
                   mc: MonteCarloSettings) -> ContactCheck:
    """Roll the coasting trials of ``mc`` (their count, seed) through the MuJoCo plant with the bat and
    ball; compare its verdicts with the fast evaluator's ``fast`` on the same trials.

    MuJoCo's own physics judges each trial (:func:`mujoco_verdict`): the ball's change of velocity
    (final minus initial; a moving ball flies at its own velocity until touched) above 1 mm/s is a
    touch, and the touch is a hit by the rule of docs/design.md §8 (a first contact by the bat's front,
    not already overlapping at the start); its direction is the ball's change of velocity in the task
    coordinates (signed in the task plane for planar tasks, unsigned from the desired direction for
    3-D tasks, as the fast evaluator reports it).
    """
    from dynshape.experiments.scene import add_bat_and_ball
    from dynshape.simulation.mujoco_engine import MujocoEngine

    engine = MujocoEngine(arm, scene=lambda spec: add_bat_and_ball(spec, arm, geometry))
    ens, _ = coasting_outcome(arm, plan, geometry, noise, mc=mc.with_engine(engine))
    hit, _, angle = mujoco_verdict(arm, geometry, ens, engine)
    return ContactCheck(name=plan.name, fast_hit=fast.hit, mujoco_hit=hit,
                        fast_angle=fast.ball_angle, mujoco_angle=angle)


def mujoco_verdict(arm: Arm, geometry: BatBall, ens: Ensemble, engine: object
                   ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], Array]:
    """MuJoCo's verdict on the trials ``ens`` rolled out by the MuJoCo ``engine`` with the bat and ball of
    ``geometry``: (hit, foul, ball angle [rad], NaN but for a hit), each (B,).

    Touched: the ball's velocity changed by more than 1 mm/s by the end. The first contact is the first
    sample at which it had; it is a hit, by the bat's front or side, if the change by then does not
    point behind the bat (its component along the bat normal there is above
    :data:`~dynshape.analysis.hitting.BEHIND` of its size, the fast evaluator's rule: a side push is
    along the face, a push from behind along -normal), and the trial did not start in
    contact (MuJoCo's own collision test on each trial's initial state finds no contact with
    penetration). Otherwise a foul.
    """
    import mujoco

    from dynshape.analysis.bat import bat_frames
    from dynshape.experiments.scene import ball_velocity

    assert ens.scene_state is not None
    v0 = geometry.ball_velocity
    change = ball_velocity(arm, ens.scene_state) - v0  # (B, K, m)
    size = np.linalg.norm(change, axis=-1)
    touched = size[:, -1] > 1e-3
    k = np.argmax(size > 1e-3, axis=1)
    rows = np.arange(size.shape[0])
    normal, _ = bat_frames(arm, geometry, ens.q[rows, k])
    first = change[rows, k]
    front = np.sum(first * normal, axis=-1) > BEHIND * size[rows, k]
    model = engine.model  # type: ignore[attr-defined]
    data = mujoco.MjData(model)
    at_start = np.zeros(size.shape[0], dtype=bool)
    scene_cols = np.arange(arm.n, model.nq)
    for b in np.flatnonzero(touched):  # did the trial start on the ball?
        data.qpos[:arm.n] = ens.q[b, 0]
        data.qpos[scene_cols] = ens.scene_state[b, 0, :scene_cols.size]
        mujoco.mj_forward(model, data)
        at_start[b] = any(data.contact[i].dist < 0 for i in range(data.ncon))
    hit = touched & front & ~at_start
    final = change[:, -1]
    u = geometry.direction
    if u.size == 2:
        angle = np.arctan2(u[0] * final[:, 1] - u[1] * final[:, 0], final @ u)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            angle = np.arccos(np.clip(final @ u / size[:, -1], -1.0, 1.0))
    return hit, touched & ~hit, np.where(hit, angle, np.nan)
