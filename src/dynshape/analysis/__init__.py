"""What the linearised arm says about noise: eq. (2)'s output controllability N, its SVD and u_max."""

from dynshape.analysis.controllability import (
    LinearArm,
    SingularDirections,
    axis_angle,
    controllability_from_state_space,
    linearise,
    output_controllability,
    singular_directions,
    singular_directions_along,
)

__all__ = [
    "LinearArm",
    "SingularDirections",
    "axis_angle",
    "controllability_from_state_space",
    "linearise",
    "output_controllability",
    "singular_directions",
    "singular_directions_along",
]
