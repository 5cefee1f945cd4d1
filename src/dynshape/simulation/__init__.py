"""Noisy trials, open loop or under a feedback controller: the rollout engines behind one contract, braking,
ensembles, Monte Carlo.

The noise models they draw from are :mod:`dynshape.noise` (shared with the linear prediction).

- :mod:`~dynshape.simulation.base` — the engine contract (:class:`RolloutEngine`, :class:`Rollout`,
  :class:`TrialStart`); :mod:`~dynshape.simulation.engines` — the engines by name;
- :mod:`~dynshape.simulation.mujoco_engine` (the plant, :mod:`~dynshape.simulation.plant`) and
  :mod:`~dynshape.simulation.numba_engine` (the compiled simulator);
- :mod:`~dynshape.simulation.feedback` — a closed-loop rollout's inputs and the law in NumPy;
- :mod:`~dynshape.simulation.brake` — the braking damper; :mod:`~dynshape.simulation.ensemble` —
  the recorded trials; :func:`monte_carlo` runs it all.
"""

from dynshape.simulation.base import Rollout, RolloutEngine, TrialStart
from dynshape.simulation.brake import Brake, brake_stiffness
from dynshape.simulation.engines import DEFAULT_ENGINE, ENGINES, make_engine
from dynshape.simulation.ensemble import Ensemble
from dynshape.simulation.monte_carlo import monte_carlo

__all__ = [
    "DEFAULT_ENGINE",
    "ENGINES",
    "Brake",
    "Ensemble",
    "Rollout",
    "RolloutEngine",
    "TrialStart",
    "brake_stiffness",
    "make_engine",
    "monte_carlo",
]
