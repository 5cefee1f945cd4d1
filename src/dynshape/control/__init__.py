"""The controller the arm runs: open loop (the paper's), or joint feedback on top of the plan's torque
(:class:`Controller`; the law is in :mod:`dynshape.control.controller` and docs/design.md §8)."""

from dynshape.control.controller import (
    CONTROLLER_KINDS,
    MAX_DELAY,
    MEASUREMENT_STREAM,
    REFERENCE_STIFF,
    Controller,
    as_controller,
    measurement_seed,
    stiff_gains,
)

__all__ = ["CONTROLLER_KINDS", "MAX_DELAY", "MEASUREMENT_STREAM", "REFERENCE_STIFF", "Controller",
           "as_controller", "measurement_seed", "stiff_gains"]
