"""The effective URDF of an arm: the one robot description that every engine reads.

A URDF file describes more than the serial arm that dynshape simulates: fingers, mimic joints,
continuous joints, joint damping and friction. :func:`effective_urdf` checks the file's numbers and
rewrites it into the text that both Pinocchio (the :class:`~dynshape.model.Arm`, hence the compiled
engine) and MuJoCo (the plant) build from, so the engines can never see different joints:

- a **locked** joint (``lock={name: value}``, [rad] or [m]) becomes a ``fixed`` joint whose origin is
  the joint's origin composed with its motion at that value (a rotation about its axis, a
  translation along it); a joint that mimics (``<mimic>``) a locked joint is locked too, at
  ``multiplier * value + offset``;
- a **mimic** joint whose leader moves is refused: no engine here models the coupling (Pinocchio
  and MuJoCo would each treat it differently, or silently not at all);
- a **continuous** joint becomes a ``revolute`` joint with the placeholder range
  ``±CONTINUOUS_RANGE``; the :class:`~dynshape.model.Arm` replaces it by ±inf and the plant makes
  the joint unlimited (as MuJoCo's own URDF import does with a continuous joint);
- joint **damping and friction** (``<dynamics damping=... friction=...>``) are modelled by every
  engine alike (``joint_dynamics="model"``, the default): the values are read into
  :attr:`EffectiveUrdf.dynamics` and the ``<dynamics>`` elements removed from the text, so that the
  :class:`~dynshape.model.Arm` hands the same viscous and smooth Coulomb friction
  (:mod:`dynshape.dynamics.friction`) to Pinocchio, the compiled engine and MuJoCo
  (``docs/design.md §8``). ``joint_dynamics="refuse"`` refuses a URDF with any non-zero;
  ``joint_dynamics="ignore"`` removes every ``<dynamics>`` element, so that every engine ignores them.

Every problem a file has is reported at once, each with the flag or the edit that fixes it
(:class:`UrdfProblems`): the numbers of its links and joints (:mod:`dynshape.urdf.values`), the
rewriting above (:mod:`dynshape.urdf.effective`), and, for an :class:`~dynshape.model.Arm`, the
Pinocchio model's chain and task frame (:mod:`dynshape.model.checks`).

Angles in [rad], lengths in [m].
"""

from dynshape.urdf.effective import CONTINUOUS_RANGE, JOINT_DYNAMICS, EffectiveUrdf, effective_urdf
from dynshape.urdf.problems import IGNORE_DYNAMICS_FIX, MODEL_DYNAMICS_FIX, TIP_FIX, UrdfProblems, lock_fix
from dynshape.urdf.values import MOVING_JOINTS

__all__ = ["CONTINUOUS_RANGE", "IGNORE_DYNAMICS_FIX", "JOINT_DYNAMICS", "MODEL_DYNAMICS_FIX", "MOVING_JOINTS",
           "TIP_FIX",
           "EffectiveUrdf", "UrdfProblems", "effective_urdf", "lock_fix"]
