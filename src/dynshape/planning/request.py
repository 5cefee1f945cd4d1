"""What :func:`~dynshape.planning.plan.plan_hit` is asked, as one value checked once at the door.

A :class:`HitRequest` holds the hitting point, the hitting velocity, and for the robust
planner the torque noise and the bat's and ball's sizes. :meth:`HitRequest.for_arm`
checks it against the arm once; the phases, the comparisons and the robust planner receive it (or
its arrays) already checked and do not check them again.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.analysis.bat import BatSize
from dynshape.errors import InfeasibleError, InvalidInputError
from dynshape.model import Arm
from dynshape.noise import NoiseModel, as_noise
from dynshape.validation import as_vector

__all__ = ["MIN_HIT_SPEED", "HitRequest"]

Array = NDArray[np.float64]

#: Slowest hitting speed [m/s] :func:`~dynshape.planning.plan.plan_hit` accepts: the swing's
#: duration grows as 1/speed and the alignment check is undefined where the task speed is below
#: 0.05 m/s.
MIN_HIT_SPEED = 0.1


@dataclass(frozen=True)
class HitRequest:
    """A hit to plan: ``target`` (m,) [m], ``velocity`` (m,) [m/s], and for the robust planner the
    ``noise`` (a :class:`~dynshape.noise.NoiseModel` or ``None``) and the bat's and ball's sizes
    ``bat`` (a :class:`~dynshape.analysis.bat.BatSize` or ``None``: the paper's).

    Build it with :meth:`for_arm`, which checks it against an arm; the constructor checks what
    needs no arm (finite vectors of one length, a hitting speed of at least
    :data:`MIN_HIT_SPEED`, the types of ``noise`` and ``bat``).
    """

    target: Array
    velocity: Array
    noise: NoiseModel | None = None
    bat: BatSize | None = None

    def __post_init__(self) -> None:
        target = as_vector("target", self.target)
        velocity = as_vector("velocity", self.velocity, target.size)
        if not 1 <= target.size <= 3:
            raise InvalidInputError(f"`target` must have 1 to 3 task coordinates, got {target.size}")
        speed = float(np.linalg.norm(velocity))
        if not speed > 0:
            raise InvalidInputError("`velocity` must be non-zero: it sets the hitting direction")
        if speed < MIN_HIT_SPEED:
            raise InvalidInputError(
                f"`velocity` has speed {speed:.3g} m/s; the planner needs at least {MIN_HIT_SPEED:g} m/s "
                "(slower swings take ever longer and their path alignment is undefined below 0.05 m/s)"
            )
        if self.noise is not None and not isinstance(self.noise, NoiseModel):
            raise InvalidInputError(f"`noise` must be a NoiseModel (e.g. GaussianWhiteNoise) or None, got "
                                    f"{type(self.noise).__name__}")
        if self.bat is not None and not isinstance(self.bat, BatSize):
            raise InvalidInputError(f"`bat` must be a BatSize (the bat's and ball's sizes) or None, got "
                                    f"{type(self.bat).__name__}")
        object.__setattr__(self, "target", target)
        object.__setattr__(self, "velocity", velocity)

    @classmethod
    def for_arm(cls, arm: Arm, target: ArrayLike, velocity: ArrayLike, *, noise: NoiseModel | None = None,
                bat: BatSize | None = None) -> HitRequest:
        """The request, checked for ``arm``: ``target`` and ``velocity`` with one value per task
        axis (``arm.m``), ``noise`` for ``arm.n`` joints, ``target`` within the arm's reach.

        Raises
        ------
        InvalidInputError
            Naming the value that is wrong and what is allowed.
        InfeasibleError
            A target farther from the arm's base than the arm reaches.
        """
        p_h = as_vector("target", target, arm.m)
        v = as_vector("velocity", velocity, arm.m)
        request = cls(target=p_h, velocity=v, noise=as_noise(noise, arm.n) if noise is not None else None,
                      bat=bat)
        base, radius = arm.reach()
        dist = float(np.linalg.norm(request.target - base))
        if dist > radius:
            raise InfeasibleError(
                f"target {np.round(request.target, 4).tolist()} m is outside the workspace: it is "
                f"{dist:.3f} m from the arm's base, and the arm reaches at most {radius:.3f} m"
            )
        return request

    @property
    def speed(self) -> float:
        """The hitting speed |velocity| [m/s]."""
        return float(np.linalg.norm(self.velocity))

    @property
    def direction(self) -> Array:
        """The hitting direction u_t (m,), the unit velocity."""
        return self.velocity / np.linalg.norm(self.velocity)
