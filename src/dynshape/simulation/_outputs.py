"""The ``out=`` buffers of :meth:`~dynshape.simulation.base.RolloutEngine.rollout`: checked once, or filled
from an engine's own arrays (an engine that does not write into them, e.g. MuJoCo's)."""

from __future__ import annotations

from dataclasses import replace
from typing import TypeVar

import numpy as np

from dynshape.errors import InvalidInputError, SimulationError

#: :class:`~dynshape.simulation.base.Rollout` (not imported: base imports this module).
Rollout = TypeVar("Rollout")

__all__ = ["check_diverged", "checked_buffers", "copied_into"]


def checked_buffers(out: Rollout, batch: int, k: int, steps: int, n: int, m: int,
                    record_torque: bool) -> Rollout:
    """``out`` after checking it holds writable C-contiguous buffers of this batch (B trials, K samples,
    S plant steps, n joints, m task coordinates); its ``torque`` must be ``None`` exactly when the torque
    is not recorded (the caller has checked it is a Rollout)."""
    if (out.torque is None) == record_torque:
        raise InvalidInputError("`out.torque` must be None exactly when record_torque is False "
                                f"(record_torque={record_torque})")
    wanted = [("q", (batch, k, n), np.float64), ("qd", (batch, k, n), np.float64),
              ("position", (batch, k, m), np.float64), ("limit_crossed", (batch,), np.bool_)]
    if record_torque:
        wanted.append(("torque", (batch, steps, n), np.float64))
    for name, shape, dtype in wanted:
        arr = getattr(out, name)
        if not (isinstance(arr, np.ndarray) and arr.shape == shape and arr.dtype == dtype
                and arr.flags.c_contiguous and arr.flags.writeable):
            got = f"{arr.shape} {arr.dtype}" if isinstance(arr, np.ndarray) else type(arr).__name__
            raise InvalidInputError(f"`out.{name}` must be a writable C-contiguous {np.dtype(dtype)} "
                                    f"array of shape {shape}; got {got}")
    return out


def copied_into(out: Rollout, res: Rollout) -> Rollout:
    """``res`` copied into the buffers of ``out``; the result holds ``out``'s arrays (and ``res``'s scene
    state, which has no buffer)."""
    for name in ("q", "qd", "position", "torque"):
        if getattr(out, name) is not None:
            np.copyto(getattr(out, name), getattr(res, name))
    crossed = None
    if res.limit_crossed is not None:
        crossed = out.limit_crossed
        np.copyto(crossed, res.limit_crossed)
    return replace(out, scene_state=res.scene_state, limit_crossed=crossed)


def check_diverged(engine: str, bad: np.ndarray) -> None:
    """Raise :class:`~dynshape.errors.SimulationError` when any trial's flag in ``bad`` (B,) bool is set
    (a state that is not finite)."""
    if bad.any():
        raise SimulationError(
            f"engine '{engine}': {int(bad.sum())} trial(s) diverged (first: row {int(np.argmax(bad))})"
        )
