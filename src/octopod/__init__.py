"""octopod: kinematics, path-following trajectories and Newton–Euler dynamics of the eight-legged,
two-module walking robot of the UNAM 2009 thesis (see ``../shared/spec``)."""

from . import jet, rotations
from .errors import InputError, ModelError, ReachError, ScenarioError, SingularityError
from .kinematics import (ANGLES, forward_kinematics, inverse_kinematics, joint_rates,
                         reach_margins)
from .model import Robot, load_robot
from .rotations import module_angular_velocity

__all__ = ["load_robot", "Robot", "forward_kinematics", "inverse_kinematics", "reach_margins",
           "joint_rates", "module_angular_velocity", "ANGLES", "InputError", "ModelError",
           "ReachError", "ScenarioError", "SingularityError", "jet", "rotations"]
__version__ = "0.1.0"
