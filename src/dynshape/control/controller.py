"""The controller the arm runs (:class:`Controller`): open loop, or joint feedback on top of the plan.

Every engine and the prediction read the same law (docs/design.md §8, "Closed loop"). At each control
sample k (the plan's own sampling period, zero-order hold; 1 ms by default) the controller measures

    y_k = quantise(q_k + v_q,k), q'_k + v_qd,k        v ~ N(0, diag(sq^2, sqd^2)), fresh every sample

(``quantise`` rounds to the encoder resolution; the noise comes from each trial's own measurement
stream, :func:`measurement_seed`), and commands

    c_k = tau_ff,k + K_k (x_d,k - y_{k-d})            x = (q, q'), K_k = s [diag(Kp), diag(Kd)]

where tau_ff is the plan's held torque, x_d its state, d the measurement delay in control samples
(before the swing the arm was held at its start: y_{j < 0} = y_0), s the gain scale. Computed torque
weights the gains by the planner's model's inertia along the plan, K_k = s M(q_d,k) [diag(Kp),
diag(Kd)]: the inertia at the desired state, not the measured one (their difference changes the
torque by a term of second order in the error). A torque-rate limit r [N m/s] bounds each change of
the command, |c_k - c_{k-1}| <= r * period (c_{-1} = tau_ff,0). Feedback and rate limit act over the
plan's tracked periods only (``SampledMotion.tracked_periods``: up to the nominal hit for a coasting
swing); after them c_k = tau_ff,k exactly. Encoder rounding is in the measurement only (the
prediction carries it as uniform noise of variance res^2 / 12). The command is not clipped to the
torque limits (as the open-loop command plus noise is not). The torque noise and a gain error act on
the command: tau = (1 + delta) c_k + w. From a trial's brake trigger on, the damper replaces the
command, feedback included.

Open loop is the controller with no gains (the default everywhere): its trials are the open-loop
trials bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dynshape.errors import InvalidInputError
from dynshape.validation import as_count, as_nonnegative, as_vector

if TYPE_CHECKING:
    from dynshape.model import Arm

__all__ = ["CONTROLLER_KINDS", "MAX_DELAY", "MEASUREMENT_STREAM", "REFERENCE_STIFF", "Controller",
           "as_controller", "measurement_seed", "stiff_gains"]

Array = NDArray[np.float64]

#: The controller kinds (the CLI's ``--controller``).
CONTROLLER_KINDS = ("open-loop", "pd", "computed-torque")
#: The spawn key's second entry of a trial's measurement stream (apart from its noise and model error).
MEASUREMENT_STREAM = 0x73656E73  # "sens"
#: The longest measurement delay [control samples].
MAX_DELAY = 1000
_MAX_GAIN = 1e9  # N m/rad or N m s/rad: beyond any real drive, and far below overflow
_MAX_SCALE = 1e6
_MAX_MEASUREMENT = 1e3  # rad, rad/s
_MAX_RESOLUTION = 1.0  # rad
_MAX_RATE = 1e12  # N m/s


def _gains(name: str, value: ArrayLike) -> Array:
    arr = as_vector(name, value).copy()
    if arr.size == 0:
        raise InvalidInputError(f"`{name}` must have one entry per joint, got none")
    if np.any(arr < 0) or np.any(arr > _MAX_GAIN):
        raise InvalidInputError(f"`{name}` must be in [0, {_MAX_GAIN:g}] for every joint, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _per_joint(name: str, value: ArrayLike, n: int, largest: float, unit: str, *,
               allow_inf: bool = False) -> Array:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise InvalidInputError(f"`{name}` must be one value or one per joint ({n}), got shape {arr.shape}")
    bad = np.isnan(arr) | (arr < 0) | ((arr > largest) & ~(allow_inf & np.isposinf(arr)))
    if np.any(bad):
        allowed = f"[0, {largest:g}]" + (" or inf" if allow_inf else "")
        raise InvalidInputError(f"`{name}` must be in {allowed} {unit} for every joint, got {arr.tolist()}")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Controller:
    """The controller: open loop, joint PD (impedance) tracking of the plan, or computed torque.

    Parameters
    ----------
    kind
        ``'open-loop'``, ``'pd'`` or ``'computed-torque'`` (:data:`CONTROLLER_KINDS`).
    kp, kd
        Stiffness [N m/rad] and damping [N m s/rad] per joint (n,), before ``gain_scale``; computed
        torque reads them as [1/s^2] and [1/s] (they multiply the inertia). Empty for open loop.
    gain_scale
        s >= 0, multiplies both gain sets (the study's sweep; 0 is open loop with the controller's
        measurement path still there).
    delay
        Measurement delay d in control samples (0 to :data:`MAX_DELAY`).
    measurement_std
        (sq, sqd): standard deviations [rad], [rad/s] of the measured q and q', one per joint each,
        (2, n); zero: exact measurements.
    resolution
        Encoder resolution [rad] per joint (n,) (the measured q is rounded to it; 0: none).
    torque_rate
        Largest change of the command [N m/s] per joint (n,); inf: none (Franka: 1000).
    """

    kind: str = "open-loop"
    kp: Array = field(default_factory=lambda: np.zeros(0))
    kd: Array = field(default_factory=lambda: np.zeros(0))
    gain_scale: float = 1.0
    delay: int = 0
    measurement_std: Array = field(default_factory=lambda: np.zeros((2, 0)))
    resolution: Array = field(default_factory=lambda: np.zeros(0))
    torque_rate: Array = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if self.kind not in CONTROLLER_KINDS:
            raise InvalidInputError(f"unknown controller '{self.kind}'; choose one of "
                                    f"{', '.join(CONTROLLER_KINDS)}")
        object.__setattr__(self, "gain_scale", as_nonnegative("gain_scale", self.gain_scale))
        if self.gain_scale > _MAX_SCALE:
            raise InvalidInputError(f"`gain_scale` must be at most {_MAX_SCALE:g}, got {self.gain_scale:g}")
        object.__setattr__(self, "delay", as_count("delay", self.delay, minimum=0, maximum=MAX_DELAY))
        if self.kind == "open-loop":
            if np.size(self.kp) or np.size(self.kd):
                raise InvalidInputError("an open-loop controller takes no gains (`kp`, `kd`); choose 'pd' or "
                                        "'computed-torque'")
            if self.delay or np.any(np.asarray(self.measurement_std) != 0) or np.any(
                    np.asarray(self.resolution) != 0) or np.any(np.isfinite(np.asarray(self.torque_rate))):
                raise InvalidInputError("a measurement delay, measurement noise, an encoder resolution or a "
                                        "torque-rate limit needs a feedback controller ('pd' or "
                                        "'computed-torque')")
            for name, shape in (("kp", (0,)), ("kd", (0,)), ("resolution", (0,)), ("torque_rate", (0,)),
                                ("measurement_std", (2, 0))):
                empty = np.zeros(shape)
                empty.setflags(write=False)
                object.__setattr__(self, name, empty)
            return
        kp, kd = _gains("kp", self.kp), _gains("kd", self.kd)
        if kp.size != kd.size:
            raise InvalidInputError(f"`kp` has {kp.size} entries and `kd` {kd.size}: give one per joint each")
        n = kp.size
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kd", kd)
        m = np.asarray(self.measurement_std, dtype=np.float64)
        if m.size == 0:
            m = np.zeros((2, n))
        elif m.shape in ((2,), (2, 1)):
            m = np.repeat(m.reshape(2, 1), n, axis=1)
        if m.shape != (2, n) or np.any(~np.isfinite(m)) or np.any(m < 0) or np.any(m > _MAX_MEASUREMENT):
            got = np.asarray(self.measurement_std).tolist()
            raise InvalidInputError(f"`measurement_std` must be (sq, sqd) >= 0 and at most "
                                    f"{_MAX_MEASUREMENT:g} (one pair or one per joint), got {got}")
        m = m.copy()
        m.setflags(write=False)
        object.__setattr__(self, "measurement_std", m)
        res = self.resolution if np.size(self.resolution) else 0.0
        object.__setattr__(self, "resolution", _per_joint("resolution", res, n, _MAX_RESOLUTION, "rad"))
        rate = self.torque_rate if np.size(self.torque_rate) else np.inf
        object.__setattr__(self, "torque_rate", _per_joint("torque_rate", rate, n, _MAX_RATE, "N m/s",
                                                           allow_inf=True))

    # -- constructors ------------------------------------------------------------------------
    @classmethod
    def open_loop(cls) -> Controller:
        """The open-loop controller (the plan's torque alone)."""
        return cls()

    @classmethod
    def pd(cls, kp: ArrayLike, kd: ArrayLike, **options: object) -> Controller:
        """Joint PD (impedance) tracking of the plan, ``options`` as the class's parameters."""
        return cls("pd", kp, kd, **options)  # type: ignore[arg-type]

    def with_gain_scale(self, scale: float) -> Controller:
        """The same controller with gain scale ``scale``."""
        return replace(self, gain_scale=scale)

    # -- what it is --------------------------------------------------------------------------
    @property
    def is_open_loop(self) -> bool:
        """True for the open-loop controller."""
        return self.kind == "open-loop"

    @property
    def n(self) -> int | None:
        """Joints it is for (``None``: open loop, any arm)."""
        return None if self.is_open_loop else int(self.kp.size)

    @property
    def has_measurement_noise(self) -> bool:
        """True when the measured q or q' is noisy."""
        return bool(np.any(self.measurement_std > 0))

    @property
    def has_rate_limit(self) -> bool:
        """True when a torque-rate limit is set."""
        return bool(np.any(np.isfinite(self.torque_rate)))

    def check_arm(self, arm: Arm) -> None:
        """Refuse a controller for another number of joints than ``arm``'s."""
        if self.n is not None and self.n != arm.n:
            raise InvalidInputError(f"the controller's gains are for {self.n} joints, the arm has {arm.n}")

    def gain_table(self, arm: Arm, q_desired: ArrayLike) -> Array:
        """The feedback gains K_k (R, n, 2n) acting on x_d - y: one row (PD; R = 1) or one per control
        sample of the desired joint positions ``q_desired`` (K, n) (computed torque: the planner's
        model's inertia at each; R = K). Open loop: (0, n, 2n)."""
        n = arm.n
        if self.is_open_loop:
            return np.zeros((0, n, 2 * n))
        self.check_arm(arm)
        base = self.gain_scale * np.concatenate([np.diag(self.kp), np.diag(self.kd)], axis=1)
        if self.kind == "pd":
            return base[None].copy()
        q = np.asarray(q_desired, dtype=np.float64)
        return np.stack([arm.mass_matrix(qk) @ base for qk in q])

    def rate_step(self, period: float) -> Array:
        """The largest change of the command per control sample of ``period`` [s], (n,) [N m]
        (inf: none)."""
        return self.torque_rate * float(period)

    def describe(self) -> str:
        """One line for reports and logs."""
        if self.is_open_loop:
            return "open loop"
        name = "PD" if self.kind == "pd" else "computed torque"
        fmt = lambda a: "(" + ", ".join(f"{v:g}" for v in a) + ")"  # noqa: E731
        parts = [f"{name} Kp = {fmt(self.kp)}, Kd = {fmt(self.kd)}"]
        if self.gain_scale != 1.0:
            parts.append(f"x {self.gain_scale:g}")
        if self.delay:
            parts.append(f"delay {self.delay} samples")
        if self.has_measurement_noise:
            parts.append(f"measurement noise sq = {fmt(self.measurement_std[0])} rad, "
                         f"sqd = {fmt(self.measurement_std[1])} rad/s")
        if np.any(self.resolution > 0):
            parts.append(f"encoder {fmt(self.resolution)} rad")
        if self.has_rate_limit:
            parts.append(f"torque rate <= {fmt(self.torque_rate)} N m/s")
        return ", ".join(parts)


def as_controller(controller: object, arm: Arm | None = None) -> Controller:
    """``controller`` as a :class:`Controller` (``None``: open loop), checked against ``arm``."""
    if controller is None:
        return Controller.open_loop()
    if not isinstance(controller, Controller):
        raise InvalidInputError(f"`controller` must be a dynshape.Controller or None, "
                                f"got {type(controller).__name__}")
    if arm is not None:
        controller.check_arm(arm)
    return controller


def measurement_seed(seed: int, trial: int) -> np.random.SeedSequence:
    """Trial ``trial``'s measurement-noise seed sequence: child ``(trial, MEASUREMENT_STREAM)`` of
    ``SeedSequence(seed)``, apart from its torque noise ``(trial,)`` and its model error. It draws
    ``standard_normal(2 n)`` per control sample k = 0, 1, ... (q's n, then q''s n), times
    :attr:`Controller.measurement_std`."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(trial), MEASUREMENT_STREAM))


_STIFF_KD_H_OVER_I = 0.075  # the reference arm's largest Kd h / M_ii (joint 2)
#: The reference arm's stiff gain set (issue 24): Kp [N m/rad], Kd [N m s/rad].
REFERENCE_STIFF = ((1000.0, 300.0, 30.0), (50.0, 15.0, 1.5))


def stiff_gains(arm: Arm) -> tuple[Array, Array]:
    """The stated stiff gain set of ``arm`` (the study's gain scale 1): the reference arm's (1000, 300, 30)
    N m/rad and (50, 15, 1.5) N m s/rad; any other arm Kd_i = min(tau_max,i / 4, 0.075 I_i / h) N m s/rad
    and Kp_i = 20 Kd_i N m/rad, with h = 1 ms and I_i the smallest diagonal inertia M_ii (armature
    included) of joint i over the middle of its range and 64 configurations drawn within the limits
    (seed 0). Both caps are the reference arm's: its Kp is 4.8-5.9 tau_max per rad, its Kd h / M_ii
    0.03-0.075; the inertia cap keeps a 1 kHz zero-order-hold loop stable on light wrists (the Kinova's
    5 tau_max per rad gives Kd h / M_ii up to 6.4: it diverges)."""
    from pathlib import Path

    from dynshape.model.reference import reference_urdf_path

    ref = Path(reference_urdf_path())
    try:  # the reference URDF, or a copy of it (a plan file's arm is rebuilt from the text it records)
        path = Path(arm.urdf_path)
        same = arm.n == 3 and (path == ref or path.read_text() == ref.read_text())
    except OSError:
        same = False
    if same:
        kp, kd = REFERENCE_STIFF
        return np.array(kp), np.array(kd)
    lo, hi = arm.lower_limits, arm.upper_limits
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(0)
    configs = np.vstack([arm.range_middle, lo + (hi - lo) * rng.random((64, arm.n))])
    inertia = np.min([np.diag(arm.mass_matrix(q)) for q in configs], axis=0)
    effort = np.asarray(arm.torque_limits, dtype=np.float64)
    kd = np.minimum(effort / 4.0, _STIFF_KD_H_OVER_I * inertia / 1e-3)
    return 20.0 * kd, kd
