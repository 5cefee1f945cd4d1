"""Dynamics of a serial chain, fast: the one front door :class:`Dynamics`, and the chain it reads.

- :class:`Dynamics` — batched kinematics, Jacobian, mass matrix, inverse and forward dynamics and
  u_max of an :class:`~dynshape.model.Arm`, unvalidated (used by the planner, the nominal torque and
  the analysis);
- :func:`chain_parameters` — the serial chain of an arm as plain arrays (what compiled kernels read);
- :func:`planar_chain` — the compiled closed forms of planar chains, behind :class:`Dynamics`;
- :mod:`dynshape.dynamics.friction` — the joint friction law every engine uses (with the armature,
  read into the chain tables and Pinocchio's model; ``docs/design.md §8``).

The ``_``-prefixed modules hold compiled kernels vectorised over a block of lanes, shared with the
compiled simulator (:mod:`dynshape.simulation.numba_engine`).
"""

from dynshape.dynamics.batched import Dynamics, canonical_sign, continuous_sign
from dynshape.dynamics.chain import PLANAR_ROWS, ChainParameters, chain_parameters
from dynshape.dynamics.planar import PlanarChain, planar_chain

__all__ = [
    "PLANAR_ROWS",
    "ChainParameters",
    "Dynamics",
    "PlanarChain",
    "canonical_sign",
    "chain_parameters",
    "continuous_sign",
    "planar_chain",
]
