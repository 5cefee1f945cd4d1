"""The lane record of the rollout kernels: what a block of lanes keeps of each plant step.

:func:`dynshape.simulation._rollout.rollout_chunk` gathers T steps of a block of ``LANES`` trials in
one C array (T + 1, rows, LANES), lane-major, and writes them out to the trial-major results (B, S, n)
every T steps, each trial's rows one contiguous run (strided writes of every step into the
results cost more than the rest of the record). A slot s holds the state at the start of step s,
what the step draws and what it records; the state after the step is the next slot's.
"""

from __future__ import annotations

from typing import NamedTuple

from numba.extending import register_jitable

__all__ = ["SlotRows", "slot_rows"]


class SlotRows(NamedTuple):
    """First row of each quantity in a slot of an n-joint chain; ``size`` rows in all."""

    q: int  #: joint positions (n) [rad] or [m], at the start of the step
    qd: int  #: joint velocities (n)
    pos: int  #: task point (x, y, z) [m], of q
    tau: int  #: torque at the start of the step (n) [N m]
    noise: int  #: the noise torque of the step (n) [N m]
    brk: int  #: 1.0 if the trial brakes in this step, else 0.0
    crossed: int  #: > 0 once a joint has left its limits (the largest excess so far)
    size: int


@register_jitable
def slot_rows(n: int) -> SlotRows:
    """The rows of a slot of an n-joint chain (callable from Python and from compiled code)."""
    return SlotRows(q=0, qd=n, pos=2 * n, tau=2 * n + 3, noise=3 * n + 3, brk=4 * n + 3, crossed=4 * n + 4,
                    size=4 * n + 5)
