"""The paper's section II-B: under torque noise the end-point error gathers along u_max.

:func:`reproduce_section2` replays the Fig. 3 motion (a rest-to-rest joint-space quintic from
q0 = (26.85, 118.0, 16.25) deg to q_f = (64.34, 70.35, -95.07) deg in 0.3 s) open loop with
Gaussian white torque noise of variance (4, 4, 4) N^2 m^2 in many trials, and compares, at
t = 0.18 s and at the goal, the principal axis of the error covariance with u_max of the output
controllability matrix at the nominal configuration. The paper gives no noise sample period for
this study; we use the same 0.1 ms as for section IV (docs/design.md §4), i.e. a per-step
variance of 0.4 N^2 m^2 at the 1 ms plant step.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dynshape.analysis import singular_directions, singular_directions_along
from dynshape.errors import InvalidInputError
from dynshape.model import Arm, reference_arm
from dynshape.motion import DEFAULT_CONTROL_PERIOD, SampledMotion, sample_motion
from dynshape.noise import GaussianWhiteNoise, NoiseModel
from dynshape.paper import FIG3_Q0_DEG, NOISE_PERIOD, SECTION2_TIME, SECTION2_TRIALS, SECTION2_VARIANCE
from dynshape.planning.comparison import fig3_trajectory
from dynshape.simulation.base import RolloutEngine
from dynshape.simulation.ensemble import Ensemble
from dynshape.simulation.monte_carlo import monte_carlo
from dynshape.trajectory import QuinticTrajectory

__all__ = [
    "SECTION2_TIMES",
    "ErrorAxis",
    "Section2Result",
    "reproduce_section2",
]

Array = NDArray[np.float64]

#: Section II-B noise variance per joint [N^2 m^2].
#: The times of Fig. 4 other than the goal [s].
SECTION2_TIMES = (SECTION2_TIME,)


@dataclass(frozen=True)
class ErrorAxis:
    """The error cloud at one time against u_max at the nominal configuration.

    Attributes
    ----------
    label
        ``"t018"`` for t = 0.18 s (``"t"`` and the time in hundredths), ``"goal"`` at the end.
    t
        Time [s].
    nominal_position
        Nominal task-point position (m,) [m].
    u_max
        Top left singular vector (m,) of N at the nominal configuration.
    principal_axis
        Principal axis (m,) of the error covariance.
    angle_deg
        Angle [deg] in [0, 90] between the two axes.
    std_along, std_across
        Standard deviations of the error along and across u_max [m].
    """

    label: str
    t: float
    nominal_position: Array
    u_max: Array
    principal_axis: Array
    angle_deg: float
    std_along: float
    std_across: float

    @property
    def elongation(self) -> float:
        """std_along / std_across."""
        return self.std_along / self.std_across if self.std_across > 0 else float("inf")

    def summary(self) -> dict[str, object]:
        """JSON-ready numbers (lengths in [m], angles in [deg])."""
        return {
            "t_s": self.t,
            "axis_vs_umax_deg": self.angle_deg,
            "std_along_m": self.std_along,
            "std_across_m": self.std_across,
            "elongation": self.elongation,
            "u_max": self.u_max.tolist(),
            "principal_axis": self.principal_axis.tolist(),
            "nominal_position_m": self.nominal_position.tolist(),
        }


@dataclass(frozen=True)
class Section2Result:
    """The section II-B study: the ensemble, u_max along the path, and the error axes.

    Attributes
    ----------
    trajectory
        The Fig. 3 quintic.
    nominal
        Its nominal torque at the control period.
    path_u_max
        u_max (K, m) at every control sample, sign continuous along the path (Fig. 3).
    ensemble
        The noisy trials (their error clouds are Fig. 4).
    points
        One :class:`ErrorAxis` per requested time, the goal last.
    """

    trajectory: QuinticTrajectory
    nominal: SampledMotion
    path_u_max: Array
    ensemble: Ensemble
    points: tuple[ErrorAxis, ...]

    @property
    def goal(self) -> ErrorAxis:
        """The error axis at the goal."""
        return self.points[-1]

    def point(self, label: str) -> ErrorAxis:
        """The error axis called ``label`` (e.g. ``"t018"``, ``"goal"``)."""
        for p in self.points:
            if p.label == label:
                return p
        raise InvalidInputError(
            f"no point '{label}'; the points are {', '.join(p.label for p in self.points)}"
        )

    def summary(self) -> dict[str, object]:
        """JSON-ready summary: ``{label: {...}}`` per point plus how the ensemble was made."""
        out: dict[str, object] = {p.label: p.summary() for p in self.points}
        out["ensemble"] = self.ensemble.describe()
        return out


def _label(t: float, goal: bool) -> str:
    return "goal" if goal else f"t{round(t * 100):03d}"


def reproduce_section2(
    arm: Arm | None = None,
    *,
    trials: int = SECTION2_TRIALS,
    seed: int = 0,
    noise: NoiseModel | None = None,
    times: Sequence[float] = SECTION2_TIMES,
    control_period: float = DEFAULT_CONTROL_PERIOD,
    engine: str | RolloutEngine = "mujoco",
    threads: int | None = None,
    progress: bool | None = None,
) -> Section2Result:
    """Reproduce section II-B: error axes of the Fig. 3 motion under torque noise.

    Parameters
    ----------
    arm
        A three-joint arm (default: the reference arm).
    trials
        Noisy trials (the paper: 50; 2000 for a precise figure).
    seed
        Seed of the noise (see :mod:`dynshape.noise`).
    noise
        Default ``GaussianWhiteNoise((4, 4, 4), period=1e-4)``.
    times
        Times [s] on the control grid at which to compare, before the goal (default 0.18 s); the
        goal is always added.
    control_period
        In [s].
    engine, threads, progress
        As in :func:`~dynshape.simulation.base.monte_carlo`.
    """
    arm = reference_arm() if arm is None else arm
    if not isinstance(arm, Arm) or arm.n != len(FIG3_Q0_DEG):
        raise InvalidInputError(
            f"section II-B needs a {len(FIG3_Q0_DEG)}-joint arm (the paper's Fig. 2 arm), got {arm!r}"
        )
    if noise is None:
        noise = GaussianWhiteNoise(np.array(SECTION2_VARIANCE), period=NOISE_PERIOD)
    trajectory = fig3_trajectory()
    nominal = sample_motion(arm, trajectory, control_period=control_period)
    want = [float(t) for t in np.atleast_1d(np.asarray(times, dtype=float))]
    off_grid = [t for t in want if np.min(np.abs(nominal.t - t)) > 1e-9]
    if off_grid:
        raise InvalidInputError(
            f"`times` must be control samples in [{nominal.t[0]:g}, {nominal.t[-1]:g}] s every "
            f"{nominal.control_period:g} s, got {off_grid}"
        )
    if isinstance(trials, (int, np.integer)) and not isinstance(trials, bool) and trials < 2:
        raise InvalidInputError(f"`trials` must be an integer >= 2 for a covariance, got {trials}")
    ens = monte_carlo(
        arm, nominal, noise, trials=trials, seed=seed, engine=engine, threads=threads,
        progress=progress,
    )
    path = singular_directions_along(arm, nominal.q, continuous=True).u_max
    points = []
    for t, goal in [*((t, False) for t in want), (float(nominal.t[-1]), True)]:
        k = ens.sample_index(t)
        u = singular_directions(arm, nominal.q[k]).u_max
        points.append(
            ErrorAxis(
                label=_label(t, goal),
                t=float(nominal.t[k]),
                nominal_position=ens.nominal_position[k].copy(),
                u_max=u,
                principal_axis=ens.principal_axis(t),
                angle_deg=float(np.rad2deg(ens.axis_angle(t, u))),
                std_along=ens.std_along(t, u),
                std_across=ens.std_across(t, u),
            )
        )
    return Section2Result(
        trajectory=trajectory, nominal=nominal, path_u_max=path, ensemble=ens, points=tuple(points)
    )
