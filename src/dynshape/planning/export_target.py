"""What an exported plan declares about the controller that runs it (``dynshape plan --ros-target``).

A plan's ROS ``JointTrajectory`` JSON and CSV carry the feedforward effort, the torque held over each
control period (``tau_hold``); the target says how a controller takes it (docs/guide/export.md):

- ``jtc-pid``: ros2_control's ``joint_trajectory_controller`` on an ``effort`` command interface, its
  PID on the position and velocity error added to the trajectory's effort (the feedforward);
- ``position-effort``: a drive with ``position, effort`` command interfaces, its own position loop
  with the effort as feedforward;
- ``franka-fci``: Franka's 1 kHz joint-torque interface, which adds gravity and the joint friction
  itself, so the effort is ``tau_hold - g(q) + tau_f(q')`` (the arm model's gravity at each sample and
  the friction compensation the plan's torque holds, ``-tau_f = b q' + f tanh(q'/v_s)``).

With a :class:`~dynshape.control.Controller` the target carries its gains. Two checks flag a plan
(:attr:`ExportTarget.flags`, written in the file and said as one warning line): its torque rate, the
largest ``|effort[k+1] - effort[k]| / h`` over its samples, above the limit (default Franka's
1000 N m/s for ``franka-fci``, none for the others), and a 1 kHz zero-order hold (the effort
interpolated linearly at every 1 ms tick, as a 1 kHz trajectory controller samples it, held for the
tick) that moves the tip at the hit more than 1 mm from the plan's target (simulated noise-free
with the compiled engine).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from dynshape.control import Controller, as_controller
from dynshape.errors import InvalidInputError
from dynshape.model import Arm
from dynshape.motion import SampledMotion

__all__ = ["CSV_META", "FRANKA_TORQUE_RATE", "HOLD_PERIOD", "HOLD_TOLERANCE", "ROS_TARGETS", "ExportTarget",
           "export_csv_writer", "export_target", "hold_shift", "read_export_csv", "torque_rate"]

Array = NDArray[np.float64]
#: The declared targets (``--ros-target``), and what each means.
ROS_TARGETS = {
    "jtc-pid": "ros2_control joint_trajectory_controller, effort command interface, PID on the error "
               "plus the trajectory's effort (feedforward)",
    "position-effort": "command interfaces position and effort: the drive's position loop with the effort "
                       "as feedforward",
    "franka-fci": "Franka FCI joint torque at 1 kHz: the robot adds gravity and joint friction, so the "
                  "effort has them removed",
}
#: Franka's joint torque-rate limit [N m/s] (the default limit of ``franka-fci``).
FRANKA_TORQUE_RATE = 1000.0
#: The period of the robot's control loop the hold check simulates [s].
HOLD_PERIOD = 1e-3
#: The largest shift of the tip at the hit the hold may cause unflagged [m].
HOLD_TOLERANCE = 1e-3
#: The CSV's first line starts with this, then the target's summary as JSON.
CSV_META = "# dynshape-export "


@dataclass(frozen=True)
class ExportTarget:
    """A plan's declared controller target and its checks.

    Attributes
    ----------
    target
        A key of :data:`ROS_TARGETS`.
    effort
        The effort to send (K, n) [N m]: ``tau_hold``, less ``removed``.
    removed
        What the target's robot adds itself (K, n) [N m] (franka-fci: g(q) - tau_f(q'); else zeros).
    controller
        The controller whose gains the target carries, or ``None`` (none declared).
    rate
        The effort's largest rate of change per joint (n,) [N m/s].
    rate_limit
        The limit it was checked against (n,) [N m/s], or ``None``.
    hold_shift
        The tip's distance at the hit from the plan's target under the 1 kHz hold [m], or ``None``
        (not checked).
    flags
        One sentence per failed check (empty: none).
    """

    target: str
    effort: Array
    removed: Array
    controller: Controller | None
    rate: Array
    rate_limit: Array | None
    hold_shift: float | None
    flags: tuple[str, ...]

    def summary(self, joint_names: tuple[str, ...]) -> dict[str, Any]:
        """The ``controller`` object written into the JSON (plain values)."""
        c = self.controller
        gains = None
        if c is not None and not c.is_open_loop:
            gains = {name: {"p": float(c.gain_scale * kp), "i": 0.0, "d": float(c.gain_scale * kd)}
                     for name, kp, kd in zip(joint_names, c.kp, c.kd)}
        return {
            "target": self.target, "meaning": ROS_TARGETS[self.target],
            "command_interfaces": ["position", "effort"] if self.target == "position-effort" else ["effort"],
            "effort": "tau_hold - g(q) + tau_f(qd)" if self.target == "franka-fci" else "tau_hold",
            "controller": None if c is None else c.describe(),
            "controller_kind": None if c is None else c.kind,
            "gains": gains,
            "gains_weighted_by_inertia": bool(c is not None and c.kind == "computed-torque"),
            "delay_periods": None if c is None else c.delay,
            "torque_rate_nm_s": self.rate.tolist(),
            "torque_rate_limit_nm_s": None if self.rate_limit is None else self.rate_limit.tolist(),
            "hold_period_s": HOLD_PERIOD, "hold_shift_m": self.hold_shift,
            "flags": list(self.flags),
        }

    def warning(self) -> str | None:
        """One line naming every flag, or ``None``."""
        return None if not self.flags else "the exported plan is flagged: " + "; ".join(self.flags)


def torque_rate(effort: Array, period: float) -> Array:
    """The largest ``|effort[k+1] - effort[k]| / period`` per joint (n,) [N m/s] (zeros for one sample)."""
    e = np.asarray(effort, dtype=float)
    if e.shape[0] < 2:
        return np.zeros(e.shape[1])
    return np.max(np.abs(np.diff(e, axis=0)), axis=0) / float(period)


def _held_at(motion: SampledMotion, period: float, t_end: float) -> SampledMotion:
    """``motion``'s held torque sampled at every ``period`` tick from its start to past ``t_end``
    (linear interpolation between its samples, clamped at the ends), each held for a tick."""
    t0 = motion.t[0]
    ticks = int(np.ceil((t_end - t0) / period - 1e-9)) + 1
    t = t0 + period * np.arange(ticks + 1)

    def at(values: Array) -> Array:
        return np.column_stack([np.interp(t, motion.t, values[:, j]) for j in range(motion.n)])

    return SampledMotion(t=t, q=at(motion.q), qd=at(motion.qd), qdd=at(motion.qdd), tau=at(motion.tau),
                         tau_hold=at(motion.tau_hold), control_period=period)


def hold_shift(arm: Arm, plan: Any, *, period: float = HOLD_PERIOD) -> float:
    """The tip's distance [m] at the plan's hit time from its target when the plan's held torque is
    resampled at ``period`` (linear interpolation at each tick, zero-order hold) and simulated
    noise-free with the compiled engine from the plan's start. Between ticks the state is a cubic
    Hermite of the recorded q and q'."""
    from dynshape.simulation.monte_carlo import monte_carlo

    motion = plan.nominal.window(0, plan.hit_index + 1)
    held = _held_at(motion, period, plan.t_hit)
    ens = monte_carlo(arm, held, None, trials=1, engine="numba", progress=False)
    q, qd, t = ens.q[0], ens.qd[0], held.t
    k = min(int(np.searchsorted(t, plan.t_hit, side="right")) - 1, t.size - 2)
    s = (plan.t_hit - t[k]) / period
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    q_hit = h00 * q[k] + h10 * period * qd[k] + h01 * q[k + 1] + h11 * period * qd[k + 1]
    return float(np.linalg.norm(arm.position(q_hit) - np.asarray(plan.target, dtype=float)))


def export_target(arm: Arm, plan: Any, target: str, *, controller: Controller | None = None,
                  rate_limit: Any = None, check_hold: bool = True) -> ExportTarget:
    """The declared target ``target`` of ``plan`` on ``arm`` (see the module docstring).

    Parameters
    ----------
    rate_limit
        The arm's torque-rate limit [N m/s], one or one per joint (default: Franka's 1000 for
        ``franka-fci``, none otherwise; a controller's own torque-rate limit where it has one).
    check_hold
        Simulate the 1 kHz hold (default ``True``).
    """
    if target not in ROS_TARGETS:
        raise InvalidInputError(f"unknown ROS target '{target}'; choose one of {', '.join(ROS_TARGETS)}")
    c = as_controller(controller, arm)
    m = plan.nominal
    removed = np.zeros_like(m.tau_hold)
    if target == "franka-fci":
        removed = np.array([arm.gravity_torque(q) - arm.friction_torque(qd) for q, qd in zip(m.q, m.qd)])
    effort = np.array(m.tau_hold, dtype=float) - removed
    rate = torque_rate(effort, m.control_period)
    limit = None
    if rate_limit is not None:
        limit = np.broadcast_to(np.asarray(rate_limit, dtype=float), (arm.n,)).copy()
    elif c.has_rate_limit:
        limit = np.array(c.torque_rate, dtype=float)
    elif target == "franka-fci":
        limit = np.full(arm.n, FRANKA_TORQUE_RATE)
    flags = []
    if limit is not None and np.any(rate > limit):
        over = [f"{name} {r:.0f} > {lim:g}" for name, r, lim in zip(plan.joint_names, rate, limit) if r > lim]
        flags.append(f"torque rate above the limit (N m/s): {', '.join(over)}")
    shift = hold_shift(arm, plan) if check_hold else None
    if shift is not None and shift > HOLD_TOLERANCE:
        flags.append(f"a {1e3 * HOLD_PERIOD:g} ms zero-order hold of the effort moves the hit "
                     f"{1e3 * shift:.2f} mm from the target (more than {1e3 * HOLD_TOLERANCE:g} mm)")
    return ExportTarget(target=target, effort=effort, removed=removed,
                        controller=None if c.is_open_loop else c, rate=rate, rate_limit=limit,
                        hold_shift=shift, flags=tuple(flags))


def export_csv_writer(plan: Any, target: ExportTarget) -> Callable[[IO[bytes]], None]:
    """The plan's CSV (one row per control period: ``t``, ``q_*``, ``qd_*``, ``qdd_*``, ``tau_*``,
    ``tau_hold_*``) with the target's ``effort_*`` columns and, as its first line, ``#
    dynshape-export`` and the target's summary as one JSON object (its flags too), as ``write(file)``."""
    m = plan.nominal
    names = tuple(plan.joint_names)
    cols = ["t"] + [f"{kind}_{j}" for kind in ("q", "qd", "qdd", "tau", "tau_hold", "effort") for j in names]
    table = np.column_stack([m.t, m.q, m.qd, m.qdd, m.tau, m.tau_hold, target.effort])
    meta = CSV_META + json.dumps(target.summary(names), allow_nan=False, separators=(",", ":"))

    def write(fh: IO[bytes]) -> None:
        fh.write((meta + "\n").encode("utf-8"))
        np.savetxt(fh, table, delimiter=",", header=",".join(cols), comments="", fmt="%.17g")

    return write


def read_export_csv(path: str | Path) -> tuple[dict[str, Array], dict[str, Any] | None]:
    """The columns of a plan's CSV by name, and its target's summary (``None``: a plain plan CSV)."""
    src = Path(path)
    if not src.is_file():
        raise InvalidInputError(f"CSV file not found: '{src}'")
    lines = src.read_text(encoding="utf-8").splitlines()
    meta = None
    if lines and lines[0].startswith(CSV_META):
        try:
            meta = json.loads(lines[0][len(CSV_META):])
        except json.JSONDecodeError as exc:
            raise InvalidInputError(f"'{src}': its first line is not the export's JSON: {exc}") from None
        lines = lines[1:]
    if not lines:
        raise InvalidInputError(f"'{src}' has no header row")
    header = lines[0].split(",")
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    if data.shape[1] != len(header):
        raise InvalidInputError(f"'{src}' has {data.shape[1]} columns and {len(header)} names")
    return {name: data[:, i] for i, name in enumerate(header)}, meta
