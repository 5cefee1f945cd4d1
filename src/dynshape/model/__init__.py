"""The robot model: :class:`Arm`, one serial arm loaded from a URDF through Pinocchio.

- :mod:`dynshape.model.arm`: the :class:`Arm` and :class:`ArmSpec` (what an arm is built from);
- :mod:`dynshape.model.checks`: the Pinocchio model built from the effective URDF and checked;
- :mod:`dynshape.model.inertia`: :class:`LinkParameters` and the inertia maxima over the joint range;
- :mod:`dynshape.model.reference`: the paper's reference arm shipped with the package;
- :mod:`dynshape.model.model_error`: :class:`ModelUncertainty`, a distribution over plants (model error).
"""

from dynshape.model.arm import MAX_ABS_Q, MAX_GRAVITY, Arm, ArmSpec
from dynshape.model.inertia import LinkParameters
from dynshape.model.model_error import ModelUncertainty, PlantParameters
from dynshape.model.reference import REFERENCE_TIP, reference_arm, reference_urdf_path

__all__ = ["MAX_ABS_Q", "MAX_GRAVITY", "REFERENCE_TIP", "Arm", "ArmSpec", "LinkParameters",
           "ModelUncertainty", "PlantParameters", "reference_arm", "reference_urdf_path"]
