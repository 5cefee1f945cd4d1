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
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.noise import NoiseModel, as_noise
from dynshape.task import MIN_HIT_SPEED, HitTask

__all__ = ["MIN_HIT_SPEED", "HitRequest"]

Array = NDArray[np.float64]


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
        shared = HitTask(target=self.target, velocity=self.velocity)  # the task's own checks, once
        if self.noise is not None and not isinstance(self.noise, NoiseModel):
            raise InvalidInputError(f"`noise` must be a NoiseModel (e.g. GaussianWhiteNoise) or None, got "
                                    f"{type(self.noise).__name__}")
        if self.bat is not None and not isinstance(self.bat, BatSize):
            raise InvalidInputError(f"`bat` must be a BatSize (the bat's and ball's sizes) or None, got "
                                    f"{type(self.bat).__name__}")
        object.__setattr__(self, "target", shared.target)
        object.__setattr__(self, "velocity", shared.velocity)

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
        task = HitTask.for_arm(arm, target, velocity)  # shapes, speed and reach
        return cls(target=task.target, velocity=task.velocity,
                   noise=as_noise(noise, arm.n) if noise is not None else None, bat=bat)

    @property
    def speed(self) -> float:
        """The hitting speed |velocity| [m/s]."""
        return HitTask(target=self.target, velocity=self.velocity).speed

    @property
    def direction(self) -> Array:
        """The hitting direction u_t (m,), the unit velocity."""
        return HitTask(target=self.target, velocity=self.velocity).direction
