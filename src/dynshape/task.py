"""The user's hitting task, as one value checked once: :class:`HitTask` (docs/design.md §8).

A task says what a user's hit must do, not how: where the ball is (``target``) and how fast and
which way the bat must meet it (``velocity``); optionally where the arm is now (``start``, with
``start_velocity``), when the ball is there (``hit_time``, or a window ``hit_time_window``), the
shortest bat path before contact (``min_run_up``), the ball's own motion (``ball_velocity``, a
constant velocity: the ball is at ``target`` at the hit) and what counts as a success (contact
and the ball leaving within ``direction_tolerance`` of the hitting direction). The bat's and the
ball's sizes travel with it (``bat``, a :class:`~dynshape.analysis.bat.BatSize`).

Times count from the swing's start: the arm is at ``start`` at t = 0 and the ball at ``target`` at
t = the hit time, which is the swing's duration. A ready pose is ``start`` (``start_velocity``
zero); a ball-flight prediction gives ``target`` (the ball's predicted position at the hit),
``hit_time`` (when it is there, counted from now) and ``ball_velocity`` (its velocity there); a
target direction for the ball is the direction of ``velocity``.

Every planner, the prediction, the Monte Carlo evaluator and the CLI read the same value; the
paper's planner chooses its own start and duration and so takes only ``target`` and ``velocity``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.analysis.bat import BatSize
from dynshape.analysis.hitting import DEFAULT_DIRECTION_TOLERANCE  # the ball within ±10° (the paper's)
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.validation import as_nonnegative, as_positive, as_vector

__all__ = [
    "DEFAULT_DIRECTION_TOLERANCE",
    "DEFAULT_MIN_RUN_UP",
    "LONGEST_HIT_TIME",
    "MIN_HIT_SPEED",
    "HitTask",
]

Array = NDArray[np.float64]

#: Slowest hitting speed [m/s] a task may ask: the swing's duration grows as 1/speed and the
#: paper's alignment check is undefined where the task speed is below 0.05 m/s.
MIN_HIT_SPEED = 0.1
#: The shortest bat path before contact [m] where the planner chooses the start (a task that fixes
#: the start has the run-up its start gives, unless it asks for one).
DEFAULT_MIN_RUN_UP = 0.10
#: The longest hit time [s] a task may ask (a swing longer than this is no hit).
LONGEST_HIT_TIME = 5.0


@dataclass(frozen=True)
class HitTask:
    """A hit to plan, check and simulate (module docs). SI units, angles in [rad].

    Attributes
    ----------
    target
        The ball's centre at the hit (m,) [m].
    velocity
        The task point's velocity at the hit (m,) [m/s]; its direction is the hitting direction
        u_t, the ball's wanted direction.
    start, start_velocity
        The arm's joint configuration [rad] and velocity [rad/s] (n,) at t = 0, or ``None``: the
        planner chooses (at rest). ``start_velocity`` needs ``start``.
    hit_time
        The fixed swing duration [s] (the ball is at ``target`` then), or ``None``.
    hit_time_window
        ``(T0, T1)`` [s], the hit time the planner may choose within, or ``None``. At most one of
        ``hit_time`` and ``hit_time_window``; neither: the planner chooses freely.
    min_run_up
        The shortest path [m] the task point travels before the hit, or ``None``:
        :data:`DEFAULT_MIN_RUN_UP` where the planner chooses the start, 0 where the task fixes it.
    bat
        The bat's and the ball's sizes (:class:`~dynshape.analysis.bat.BatSize`, the paper's).
    ball_velocity
        The ball's constant velocity (m,) [m/s] (zero: a ball at rest); it is at ``target`` at the
        nominal hit.
    direction_tolerance
        A hit is a success when the ball leaves within this angle [rad] of u_t (0 < tol <= pi).
    """

    target: Array
    velocity: Array
    start: Array | None = None
    start_velocity: Array | None = None
    hit_time: float | None = None
    hit_time_window: tuple[float, float] | None = None
    min_run_up: float | None = None
    bat: BatSize = field(default_factory=BatSize)
    ball_velocity: Array | None = None
    direction_tolerance: float = DEFAULT_DIRECTION_TOLERANCE

    def __post_init__(self) -> None:
        target = as_vector("target", self.target)
        if not 1 <= target.size <= 3:
            raise InvalidInputError(f"`target` must have 1 to 3 task coordinates, got {target.size}")
        velocity = as_vector("velocity", self.velocity, target.size)
        speed = float(np.linalg.norm(velocity))
        if not speed > 0:
            raise InvalidInputError("`velocity` must be non-zero: it sets the hitting direction")
        if speed < MIN_HIT_SPEED:
            raise InvalidInputError(
                f"`velocity` has speed {speed:.3g} m/s; the planner needs at least {MIN_HIT_SPEED:g} m/s "
                "(slower swings take ever longer and their path alignment is undefined below 0.05 m/s)"
            )
        start = None if self.start is None else as_vector("start", self.start)
        if self.start_velocity is not None and start is None:
            raise InvalidInputError("`start_velocity` needs `start`: give the configuration it moves from")
        start_velocity = (None if start is None else np.zeros(start.size) if self.start_velocity is None
                          else as_vector("start_velocity", self.start_velocity, start.size))
        if self.hit_time is not None and self.hit_time_window is not None:
            raise InvalidInputError("give the hit time once: `hit_time` (fixed) or `hit_time_window`, "
                                    "not both")
        hit_time = None if self.hit_time is None else _time("hit_time", self.hit_time)
        window = None
        if self.hit_time_window is not None:
            pair = as_vector("hit_time_window", self.hit_time_window, 2)
            window = (_time("hit_time_window[0]", pair[0]), _time("hit_time_window[1]", pair[1]))
            if window[0] > window[1]:
                raise InvalidInputError(f"`hit_time_window` {list(window)} s must be (earliest, latest), "
                                        "earliest <= latest")
        run_up = None if self.min_run_up is None else as_nonnegative("min_run_up", self.min_run_up)
        if run_up is not None and run_up > 10.0:
            raise InvalidInputError(f"`min_run_up` {run_up:g} m is longer than any arm's swing; "
                                    "allowed 0 to 10 m")
        if not isinstance(self.bat, BatSize):
            raise InvalidInputError(f"`bat` must be a BatSize (the bat's and ball's sizes), got "
                                    f"{type(self.bat).__name__}")
        ball_velocity = (np.zeros(target.size) if self.ball_velocity is None
                         else as_vector("ball_velocity", self.ball_velocity, target.size))
        tol = as_positive("direction_tolerance", self.direction_tolerance)
        if tol > np.pi:
            raise InvalidInputError(f"`direction_tolerance` {np.rad2deg(tol):g} deg is more than 180 deg; "
                                    "allowed (0, 180] deg")
        for name, value in (("target", target), ("velocity", velocity), ("start", start),
                            ("start_velocity", start_velocity), ("hit_time", hit_time),
                            ("hit_time_window", window), ("min_run_up", run_up),
                            ("ball_velocity", ball_velocity), ("direction_tolerance", tol)):
            object.__setattr__(self, name, value)

    @classmethod
    def for_arm(cls, arm: Arm, target: ArrayLike, velocity: ArrayLike, **given: object) -> HitTask:
        """The task (keywords as the attributes), checked for ``arm``: ``target``, ``velocity`` and
        ``ball_velocity`` with one value per task axis (``arm.m``), ``start`` and ``start_velocity``
        one per joint (``arm.n``), ``start`` within the joint limits and ``start_velocity`` within
        the velocity limits, ``target`` within the arm's reach.

        Raises
        ------
        InvalidInputError
            Naming the value that is wrong and what is allowed.
        InfeasibleError
            A target farther from the arm's base than the arm reaches.
        """
        p_h = as_vector("target", target, arm.m)
        v = as_vector("velocity", velocity, arm.m)
        task = cls(target=p_h, velocity=v, **given)  # type: ignore[arg-type]
        return task.check(arm)

    def check(self, arm: Arm) -> HitTask:
        """This task, checked for ``arm`` (see :meth:`for_arm`); returns ``self``."""
        if self.target.size != arm.m:
            raise InvalidInputError(f"the task has {self.target.size} task coordinates, the arm "
                                    f"{arm.m} task axes ({''.join('xyz'[a] for a in arm.task_axes)})")
        if self.start is not None:
            q0 = arm.check_q(self.start, "start")
            if not arm.within_limits(q0):
                lo, hi = np.rad2deg(arm.lower_limits), np.rad2deg(arm.upper_limits)
                bad = [f"{name} {np.rad2deg(x):.4g} deg not in [{a:.4g}, {b:.4g}]"
                       for name, x, a, b in zip(arm.joint_names, q0, lo, hi)
                       if not a - 1e-7 <= np.rad2deg(x) <= b + 1e-7]
                raise InvalidInputError(f"`start` is outside the joint limits: {'; '.join(bad)}")
            assert self.start_velocity is not None
            over = np.abs(self.start_velocity) > arm.velocity_limits * (1 + 1e-9)
            if np.any(over):
                bad = [f"{name} {np.rad2deg(x):.4g} deg/s (limit {np.rad2deg(lim):.4g})"
                       for name, x, lim, o in zip(arm.joint_names, self.start_velocity,
                                                  arm.velocity_limits, over) if o]
                raise InvalidInputError(f"`start_velocity` is over the joint velocity limits: "
                                        f"{'; '.join(bad)}")
        base, radius = arm.reach()
        dist = float(np.linalg.norm(self.target - base))
        if dist > radius:
            raise InfeasibleError(
                f"target {np.round(self.target, 4).tolist()} m is outside the workspace: it is "
                f"{dist:.3f} m from the arm's base, and the arm reaches at most {radius:.3f} m"
            )
        return self

    @property
    def speed(self) -> float:
        """The hitting speed |velocity| [m/s]."""
        return float(np.linalg.norm(self.velocity))

    @property
    def direction(self) -> Array:
        """The hitting direction u_t (m,), the unit velocity."""
        return self.velocity / np.linalg.norm(self.velocity)

    @property
    def fixes_start(self) -> bool:
        """Whether the task fixes where the arm starts."""
        return self.start is not None

    @property
    def duration_bounds(self) -> tuple[float, float] | None:
        """The swing durations the task allows, ``(T0, T1)`` [s] (T0 = T1 for a fixed hit time), or
        ``None`` where the planner chooses."""
        if self.hit_time is not None:
            return (self.hit_time, self.hit_time)
        return self.hit_time_window

    @property
    def run_up(self) -> float:
        """The shortest path [m] before contact the task asks (see ``min_run_up``)."""
        if self.min_run_up is not None:
            return self.min_run_up
        return 0.0 if self.fixes_start else DEFAULT_MIN_RUN_UP

    @property
    def moving_ball(self) -> bool:
        """Whether the ball moves."""
        return bool(np.any(self.ball_velocity != 0))

    @property
    def constrained(self) -> bool:
        """Whether the task holds anything beyond the target and velocity the paper's planner takes
        (a start, a hit time, a run-up, a moving ball or a non-default tolerance)."""
        return (self.fixes_start or self.duration_bounds is not None or self.min_run_up is not None
                or self.moving_ball or self.direction_tolerance != DEFAULT_DIRECTION_TOLERANCE)

    def summary(self) -> dict[str, object]:
        """JSON-ready, in the CLI's units (degrees at the edge, metres, seconds)."""
        def vec(x: Array | None, deg: bool = False) -> list[float] | None:
            return None if x is None else [float(v) for v in (np.rad2deg(x) if deg else x)]

        return {
            "target_m": vec(self.target), "velocity_m_s": vec(self.velocity),
            "start_deg": vec(self.start, deg=True),
            "start_velocity_deg_s": vec(self.start_velocity, deg=True),
            "hit_time_s": self.hit_time,
            "hit_time_window_s": list(self.hit_time_window) if self.hit_time_window else None,
            "min_run_up_m": self.run_up, "ball_velocity_m_s": vec(self.ball_velocity),
            "ball_diameter_m": self.bat.ball_diameter, "bat_width_m": self.bat.bat_width,
            "direction_tolerance_deg": float(np.rad2deg(self.direction_tolerance)),
        }


def _time(name: str, value: float) -> float:
    t = as_positive(name, value)
    if t > LONGEST_HIT_TIME:
        raise InvalidInputError(f"`{name}` {t:g} s is longer than any hit; "
                                f"allowed (0, {LONGEST_HIT_TIME:g}] s")
    return t
