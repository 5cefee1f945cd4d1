"""What a hit prediction says: :class:`HitPrediction`, the predicted outcome of noisy swings of one
motion at one ball (:func:`~dynshape.analysis.hit_prediction.predict_hit` computes it)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis.covariance import ErrorPrediction

__all__ = ["HitPrediction", "no_crossing_prediction"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class HitPrediction:
    """The predicted outcome of noisy swings of one motion at one ball.

    Attributes
    ----------
    hit_probability
        Predicted P_hit in [0, 1].
    lateral_offset_mean, lateral_offset_std
        Of the ball's offset along the bat face at the crossing [m], over trials that cross (3-D:
        along the paddle's ``face`` axis; ``side_offset_*`` along its ``side`` axis).
    timing_mean, timing_std
        When the bat's face reaches the ball's plane [s] (absolute), over trials that cross.
    ball_direction_mean, ball_direction_std
        Of the bat normal's angle to the desired direction at the crossing [rad], over hits: the
        ball's direction for a hit on the face (3-D: the unsigned angle, over each node's Gaussian
        remainder).
    no_crossing
        Probability that the bat never reaches the ball's plane within the window.
    task_covariance_at_hit
        (m, m) [m^2] at the nominal hitting sample.
    noise_direction_vs_umax
        Angle [rad] between the predicted noise direction and eq. (2)'s u_max at the nominal hit.
    valid
        Whether the linear method can be trusted here (see ``flags``).
    flags
        Why not, or what to watch: short sentences.
    nodes, weights, node_offset, node_hit_probability, node_pass_time
        The quadrature: timing variable values (J,) (3-D: (J, 2), the timing and the turn of the
        normal, see ``turn_nodes``), their weights (J,) summing to 1, each node's
        crossing offset [m] ((J,) planar, (J, 2) on (face, side) in 3-D, as
        :attr:`~dynshape.analysis.hitting.HitOutcome.lateral_offset`; NaN: no crossing), its hit
        probability and its crossing time [s].
    errors
        The linear covariance the prediction was built on.
    side_offset_mean, side_offset_std
        3-D: of the offset along the paddle's side axis [m] (NaN for a planar task).
    success_probability
        P(contact and the ball within ``direction_tolerance`` of the hitting direction) in [0, 1]
        (docs/design.md §8).
    direction_tolerance
        The success criterion's angle [rad].
    """

    hit_probability: float
    lateral_offset_mean: float
    lateral_offset_std: float
    timing_mean: float
    timing_std: float
    ball_direction_mean: float
    ball_direction_std: float
    no_crossing: float
    task_covariance_at_hit: Array
    noise_direction_vs_umax: float
    valid: bool
    flags: tuple[str, ...]
    nodes: Array
    weights: Array
    node_offset: Array
    node_hit_probability: Array
    node_pass_time: Array
    errors: ErrorPrediction
    side_offset_mean: float = float("nan")
    side_offset_std: float = float("nan")
    success_probability: float = float("nan")
    direction_tolerance: float = float("nan")

    @property
    def contact_probability(self) -> float:
        """P(contact): a sound hit (the same as :attr:`hit_probability`)."""
        return self.hit_probability

    @property
    def direction_probability(self) -> float:
        """P(the ball within the tolerance | contact) (NaN without a contact)."""
        if not self.hit_probability > 0:
            return float("nan")
        return float(min(self.success_probability / self.hit_probability, 1.0))

    def summary(self) -> dict[str, object]:
        """JSON-ready: probability, offsets [mm], timing [ms], direction [deg], covariance, verdict."""
        def f(x: float) -> float | None:
            return float(x) if np.isfinite(x) else None

        return {
            "hit_probability": float(self.hit_probability),
            "p_contact": float(self.hit_probability),
            "p_direction": f(self.direction_probability),
            "p_success": f(self.success_probability),
            "direction_tolerance_deg": f(np.rad2deg(self.direction_tolerance)),
            "lateral_offset_mm": {"mean": f(1e3 * self.lateral_offset_mean),
                                  "std": f(1e3 * self.lateral_offset_std)},
            **({"side_offset_mm": {"mean": f(1e3 * self.side_offset_mean),
                                   "std": f(1e3 * self.side_offset_std)}}
               if np.isfinite(self.side_offset_mean) else {}),
            "timing_std_ms": f(1e3 * self.timing_std),
            "ball_direction_std_deg": f(np.rad2deg(self.ball_direction_std)),
            "no_crossing": float(self.no_crossing),
            "task_covariance_at_hit": self.task_covariance_at_hit.tolist(),
            "noise_direction_vs_umax_deg": f(np.rad2deg(self.noise_direction_vs_umax)),
            "valid": bool(self.valid),
            "flags": list(self.flags),
        }


def no_crossing_prediction(errors: ErrorPrediction, task: Array, angle: float,
                           tolerance: float = float("nan")) -> HitPrediction:
    """The prediction for a motion whose noise-free swing never reaches the ball's plane: no hit."""
    nan = float("nan")
    empty = np.zeros(0)
    return HitPrediction(
        hit_probability=0.0, lateral_offset_mean=nan, lateral_offset_std=nan, timing_mean=nan,
        timing_std=nan, ball_direction_mean=nan, ball_direction_std=nan, no_crossing=1.0,
        task_covariance_at_hit=task, noise_direction_vs_umax=angle, valid=False,
        flags=("the noise-free motion never reaches the ball's plane",), nodes=empty, weights=empty,
        node_offset=empty, node_hit_probability=empty, node_pass_time=empty, errors=errors,
        success_probability=0.0, direction_tolerance=tolerance,
    )
