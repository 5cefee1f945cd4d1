"""Model error: a seeded distribution over the plant's parameters, one plant per Monte Carlo trial.

An identified model is off by several percent (issue 23; docs/design.md §8). :class:`ModelUncertainty`
is that error as a value: a spread per kind of parameter, from which every trial of a Monte Carlo
draws its own plant (:class:`PlantParameters`), and whose mean and covariance the linear prediction
carries (:func:`dynshape.analysis.covariance.predict_errors`).

The parameters and their distributions (each moving body of the arm: the composite body a joint
moves, as Pinocchio merges the links fixed to it; each draw independent):

========== =========================================== =============================== ============
key        what it perturbs                             draw                            mean
========== =========================================== =============================== ============
mass       the body's mass m [kg], relative             m x U(1 - a, 1 + a)             m
inertia    the body's rotational inertia about its      I_c x U(1 - a, 1 + a) (one      I_c
           centre of mass I_c [kg m^2], relative        factor per body: stays SPD)
com        the centre of mass [m], absolute             c + U(-d, d) on each of x, y, z c
           (joint frame)
friction   the joint's Coulomb level f [N m],           U(max(0, f - F), f + F)         see left
           absolute
armature   the joint's armature (reflected rotor        A x U(1 - a, 1 + a)             A
           inertia) [kg m^2], relative
========== =========================================== =============================== ============

Friction must stay >= 0, so its draw is uniform on ``[max(0, f - F), f + F]``: symmetric about the
model's level when that level is at least F, and with a non-zero mean otherwise. On an arm without
friction (the reference arm, f = 0) it is U(0, F), of mean F / 2: a bias of the plant's mean, which the
prediction carries (its ``mean_offset``). A relative spread of a parameter that is zero in the model
(the armature of an arm that has none) draws zero.

Replayable trial by trial: trial ``i`` under seed ``s`` draws from its own generator, seeded by the
child ``(i, MODEL_ERROR_STREAM)`` of ``s``'s seed sequence (:func:`model_error_seed`), independent of
the torque noise's stream of the same trial (``(i,)``, :func:`dynshape.noise.trial_seed`): adding a
model error leaves every trial's noise as it was, and one trial's plant is drawn alone, equal to that
trial's in any batch. A trial draws ``7 n`` uniform numbers in a fixed order (mass, inertia, com x y z,
friction, armature, joint by joint), whatever the spreads, so that one spread never changes the
draws of another parameter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np
from numpy.typing import NDArray

from dynshape.errors import InvalidInputError
from dynshape.model.arm import Arm
from dynshape.validation import as_count

__all__ = ["MODEL_ERROR_KEYS", "MODEL_ERROR_STREAM", "ModelUncertainty", "PlantParameters", "as_model_error",
           "model_error_seed"]

Array = NDArray[np.float64]

#: The spawn-key word of the model error's stream inside a trial's seed sequence ("model" in ASCII).
MODEL_ERROR_STREAM = 0x6D6F64656C
#: The keys of a :meth:`ModelUncertainty.parse` specification, with their units and meaning.
MODEL_ERROR_KEYS = {
    "mass": "relative spread of each link's mass: mass x U(1-a, 1+a)",
    "inertia": "relative spread of each link's rotational inertia about its centre of mass: x U(1-a, 1+a)",
    "com": "each link's centre of mass shifted by U(-d, d) [m] along each of its joint frame's x, y, z",
    "friction": "each joint's Coulomb friction drawn U(max(0, f-F), f+F) [N m] (f: the model's)",
    "armature": "relative spread of each joint's armature: armature x U(1-a, 1+a)",
}
_KEYS = ", ".join(MODEL_ERROR_KEYS)
_RELATIVE = ("mass", "inertia", "armature")
#: Largest relative spread (a mass or an inertia must stay positive), com shift [m], friction [N m].
MAX_RELATIVE = 0.9
MAX_COM = 1.0
MAX_FRICTION = 1e4


def model_error_seed(seed: int, trial: int) -> np.random.SeedSequence:
    """The seed sequence of trial ``trial``'s plant under ``seed``: the child ``(trial,
    MODEL_ERROR_STREAM)`` of ``np.random.SeedSequence(seed)``, apart from its noise's ``(trial,)``."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError(f"`seed` must be a non-negative integer, got {seed!r}")
    trial = as_count("trial", trial, minimum=0)
    return np.random.SeedSequence(int(seed), spawn_key=(trial, MODEL_ERROR_STREAM))


@dataclass(frozen=True)
class PlantParameters:
    """The parameters a model error perturbs, of one plant (shapes below) or of B trials (a batch axis
    first on every field).

    Attributes
    ----------
    mass
        Each moving body's mass (n,) [kg].
    com
        Its centre of mass (n, 3) [m] in the joint frame.
    inertia
        Its rotational inertia about the centre of mass (n, 3, 3) [kg m^2] in the joint frame.
    friction
        Each joint's Coulomb friction level (n,) [N m].
    armature
        Each joint's armature (n,) [kg m^2].
    """

    mass: Array
    com: Array
    inertia: Array
    friction: Array
    armature: Array

    def __post_init__(self) -> None:
        mass = np.array(self.mass, dtype=float)
        lead = mass.shape[:-1]
        n = mass.shape[-1] if mass.ndim else 0
        shapes = {"mass": (n,), "com": (n, 3), "inertia": (n, 3, 3), "friction": (n,), "armature": (n,)}
        for f in fields(self):
            value = np.array(getattr(self, f.name), dtype=float)
            if mass.ndim not in (1, 2) or value.shape != lead + shapes[f.name]:
                raise InvalidInputError(f"`{f.name}` must have shape {lead + shapes[f.name]}, "
                                        f"got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise InvalidInputError(f"`{f.name}` must be finite")
            value.setflags(write=False)
            object.__setattr__(self, f.name, value)

    @classmethod
    def of(cls, arm: Arm) -> PlantParameters:
        """The parameters of ``arm``'s own model (n joints)."""
        if not isinstance(arm, Arm):
            raise InvalidInputError(f"`arm` must be a dynshape.Arm, got {type(arm).__name__}")
        links = arm.link_parameters()
        return cls(mass=np.array([lk.mass for lk in links]), com=np.array([lk.com for lk in links]),
                   inertia=np.array([lk.inertia for lk in links]), friction=np.array(arm.joint_friction),
                   armature=np.array(arm.joint_armature))

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.mass.shape[-1])

    @property
    def trials(self) -> int | None:
        """Number of trials B of a batch; ``None`` for one plant."""
        return int(self.mass.shape[0]) if self.mass.ndim == 2 else None

    def trial(self, b: int) -> PlantParameters:
        """Trial ``b`` of a batch, as one plant."""
        if self.trials is None:
            raise InvalidInputError("these are the parameters of one plant, not of a batch of trials")
        return PlantParameters(*(getattr(self, f.name)[b] for f in fields(self)))

    def rows(self, lo: int, hi: int) -> PlantParameters:
        """Trials ``lo ... hi - 1`` of a batch."""
        if self.trials is None:
            raise InvalidInputError("these are the parameters of one plant, not of a batch of trials")
        return PlantParameters(*(getattr(self, f.name)[lo:hi] for f in fields(self)))

    @classmethod
    def stack(cls, plants: list[PlantParameters]) -> PlantParameters:
        """The batch (B, ...) of B single plants."""
        return cls(*(np.stack([getattr(p, f.name) for p in plants]) for f in fields(cls)))


@dataclass(frozen=True)
class ModelUncertainty:
    """The model error as a distribution over plants (the module's table): half-widths per kind.

    Parameters
    ----------
    mass, inertia, armature
        Relative half-widths a in [0, 0.9]: the parameter times U(1 - a, 1 + a).
    com
        Half-width d [m] in [0, 1] of each centre-of-mass coordinate's shift U(-d, d).
    friction
        Half-width F [N m] >= 0 of each joint's Coulomb level, drawn U(max(0, f - F), f + F).

    Examples
    --------
    >>> spread = ModelUncertainty.parse("mass=0.1,friction=0.3")
    >>> spread.mass, spread.friction, spread.inertia
    (0.1, 0.3, 0.0)
    """

    mass: float = 0.0
    inertia: float = 0.0
    com: float = 0.0
    friction: float = 0.0
    armature: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise InvalidInputError(f"model error `{f.name}` must be a number, got {value!r}")
            value = float(value)
            top = MAX_RELATIVE if f.name in _RELATIVE else (MAX_COM if f.name == "com" else MAX_FRICTION)
            if not (math.isfinite(value) and 0.0 <= value <= top):
                unit = {"com": " m", "friction": " N m"}.get(f.name, " (relative)")
                raise InvalidInputError(f"model error `{f.name}` must be in [0, {top:g}]{unit}, "
                                        f"got {value!r}")
            object.__setattr__(self, f.name, value)

    @classmethod
    def parse(cls, spec: str) -> ModelUncertainty:
        """From ``"key=value,key=value"`` with the keys of :data:`MODEL_ERROR_KEYS` (each at most once;
        the others zero), e.g. ``"mass=0.1,inertia=0.1,com=0.005,friction=0.3,armature=0.05"``."""
        if not isinstance(spec, str) or not spec.strip():
            raise InvalidInputError(f"a model error needs key=value pairs (keys {_KEYS}), got {spec!r}")
        values: dict[str, float] = {}
        for part in spec.split(","):
            key, eq, text = (s.strip() for s in part.partition("="))
            if not eq or not key:
                raise InvalidInputError(f"model error: {part.strip()!r} is not key=value "
                                        f"(e.g. mass=0.1; keys {_KEYS})")
            if key not in MODEL_ERROR_KEYS:
                raise InvalidInputError(f"model error: unknown key {key!r}; choose from {_KEYS}")
            if key in values:
                raise InvalidInputError(f"model error: {key!r} is given twice")
            try:
                values[key] = float(text)
            except ValueError:
                raise InvalidInputError(f"model error: {key}={text!r} is not a number") from None
        return cls(**values)

    @property
    def is_zero(self) -> bool:
        """Whether every spread is zero (every trial's plant is the model)."""
        return all(getattr(self, f.name) == 0.0 for f in fields(self))

    def spec(self) -> str:
        """The :meth:`parse` text of this value (its non-zero keys; ``"mass=0"`` when all are zero)."""
        parts = [f"{f.name}={getattr(self, f.name):g}" for f in fields(self) if getattr(self, f.name)]
        return ",".join(parts) or "mass=0"

    def describe(self) -> dict[str, object]:
        """A JSON-ready description: each spread with its unit and distribution."""
        return {
            "kind": "model-error",
            "spec": self.spec(),
            "mass_relative": self.mass,
            "inertia_relative": self.inertia,
            "com_m": self.com,
            "friction_Nm": self.friction,
            "armature_relative": self.armature,
            "distributions": dict(MODEL_ERROR_KEYS),
        }

    # -- the distribution ----------------------------------------------------------------------------
    def _bounds(self, model: PlantParameters) -> tuple[Array, Array]:
        """The friction draw's interval (lo, hi) (n,) [N m]."""
        f = model.friction
        return np.maximum(0.0, f - self.friction), f + self.friction

    def from_uniforms(self, arm: Arm, u: Array) -> PlantParameters:
        """The plants of the uniform numbers u (7, n) (one plant) or (B, 7, n) (a batch) in [0, 1), each
        trial's ``Generator.random((7, n))``: rows mass, inertia, com x, y, z, friction, armature."""
        model = PlantParameters.of(arm)
        u = np.asarray(u, dtype=float)
        if u.shape[-2:] != (7, model.n) or u.ndim not in (2, 3):
            raise InvalidInputError(f"`u` must have shape (7, {model.n}) or (B, 7, {model.n}), got {u.shape}")
        c = 2.0 * u - 1.0  # U(-1, 1)
        lo, hi = self._bounds(model)
        return PlantParameters(
            mass=model.mass * (1.0 + self.mass * c[..., 0, :]),
            inertia=model.inertia * (1.0 + self.inertia * c[..., 1, :])[..., None, None],
            com=model.com + self.com * np.swapaxes(c[..., 2:5, :], -1, -2),
            friction=lo + (hi - lo) * u[..., 5, :],
            armature=model.armature * (1.0 + self.armature * c[..., 6, :]),
        )

    def draw(self, arm: Arm, seed: int, trial: int) -> PlantParameters:
        """The plant of trial ``trial`` under ``seed`` (replayable alone; see the module docs)."""
        rng = np.random.default_rng(model_error_seed(seed, trial))
        return self.from_uniforms(arm, rng.random((7, arm.n)))

    def draw_trials(self, arm: Arm, seed: int, *, trials: int, first_trial: int = 0) -> PlantParameters:
        """The plants (B, ...) of trials ``first_trial ... first_trial + trials - 1`` under ``seed``
        (each :meth:`draw`; the engines draw the same numbers compiled)."""
        count = as_count("trials", trials, minimum=1)
        first = as_count("first_trial", first_trial, minimum=0)
        u = np.empty((count, 7, arm.n))
        for b in range(count):
            u[b] = np.random.default_rng(model_error_seed(seed, first + b)).random((7, arm.n))
        return self.from_uniforms(arm, u)

    def mean(self, arm: Arm) -> PlantParameters:
        """The mean plant: the model's parameters, the friction at the middle of its interval."""
        model = PlantParameters.of(arm)
        lo, hi = self._bounds(model)
        return replace(model, friction=0.5 * (lo + hi))

    def spreads(self, arm: Arm) -> tuple[tuple[str, int, int, float], ...]:
        """The independent parameters the spread moves, each as (kind, joint, axis, standard deviation):
        kind one of the keys, axis 0-2 for ``com`` (else 0); the deviation in the parameter's unit
        ([kg], the inertia's factor (dimensionless), [m], [N m], [kg m^2]). Only those with a non-zero
        deviation. A uniform half-width w has the deviation w / sqrt(3)."""
        model = PlantParameters.of(arm)
        lo, hi = self._bounds(model)
        r3 = math.sqrt(3.0)
        out: list[tuple[str, int, int, float]] = []
        for j in range(model.n):
            out.append(("mass", j, 0, self.mass * model.mass[j] / r3))
            out.append(("inertia", j, 0, self.inertia / r3 if np.any(model.inertia[j]) else 0.0))
            out.extend(("com", j, a, self.com / r3) for a in range(3))
            out.append(("friction", j, 0, (hi[j] - lo[j]) / (2.0 * r3)))
            out.append(("armature", j, 0, self.armature * model.armature[j] / r3))
        return tuple(s for s in out if s[3] > 0.0)


def as_model_error(value: object) -> ModelUncertainty | None:
    """``value`` checked to be ``None`` or a :class:`ModelUncertainty` (raises naming ``model_error``)."""
    if value is not None and not isinstance(value, ModelUncertainty):
        raise InvalidInputError(f"`model_error` must be a ModelUncertainty (e.g. ModelUncertainty.parse("
                                f"'mass=0.1')) or None, got {type(value).__name__}")
    return value


def perturbed(plant: PlantParameters, kind: str, joint: int, axis: int, delta: float) -> PlantParameters:
    """``plant`` (one plant) with one parameter of :meth:`ModelUncertainty.spreads` moved by ``delta`` (in
    its unit; the inertia's by a factor ``1 + delta``)."""
    if kind == "mass":
        mass = plant.mass.copy()
        mass[joint] += delta
        return replace(plant, mass=mass)
    if kind == "inertia":
        inertia = plant.inertia.copy()
        inertia[joint] *= 1.0 + delta
        return replace(plant, inertia=inertia)
    if kind == "com":
        com = plant.com.copy()
        com[joint, axis] += delta
        return replace(plant, com=com)
    if kind in ("friction", "armature"):
        value = getattr(plant, kind).copy()
        value[joint] += delta
        return replace(plant, **{kind: value})
    raise InvalidInputError(f"unknown model parameter {kind!r}; choose from {', '.join(MODEL_ERROR_KEYS)}")
