"""dqgravity: gravity compensation torques and forces with dual-quaternion centroids.

>>> import dqgravity as dqg
>>> robot = dqg.load("ur5")
>>> tau = robot.gravity_torques([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
"""

from . import calls  # noqa: F401 - binds the calls to Model (the front door), before any use
from ._errors import (
    DQGravityError,
    InputError,
    ModelError,
    ParseError,
    RobotFileNotFoundError,
    UnknownModelError,
    WriteError,
)
from .algebra.centroid import (
    Centroid,
    centroid_compact,
    centroid_dq,
    centroid_location,
    centroid_mass,
    centroid_transform,
)
from .algebra.dual_quaternion import (
    DQ_IDENTITY,
    dqconj,
    dqconj_neg_dual,
    dqfrom_rt,
    dqmul,
    dqrotation,
    dqtransform_point,
    dqtranslation,
)
from .algebra.inertia import RigidBody
from .algebra.quaternion import (
    qconj,
    qfrom_axis_angle,
    qfrom_matrix,
    qfrom_rpy,
    qmul,
    qrotate,
    qrotate_inverse,
    qto_matrix,
)
from .analysis.actuation import actuator_efforts
from .analysis.compensator import Compensator, Friction, Limits
from .analysis.envelope import TorqueEnvelope, torque_envelope
from .analysis.plots import plot_envelope, plot_sweep
from .analysis.sweep import TorqueSweep, torque_sweep
from .calls import (
    base_wrench,
    dynamics_regressor,
    inverse_dynamics,
    mass_matrix,
    nonlinear_effects,
)
from .fast.codegen import generate_c
from .fast.compiled import CompiledGravity
from .fast.core import FastPathWarning, fast_path_available
from .identification import (
    Calibration,
    IdentificationError,
    PayloadEstimate,
    PlausibilityWarning,
    RobotIdentification,
    ToolEstimate,
    calibrate,
    identify_payload,
    identify_robot,
    identify_tool,
    suggest_poses,
    tool_wrench,
)
from .identification.logs import differentiate_log
from .identification.servo_gains import identify_position_gains
from .io.dh import from_dh
from .io.load import load
from .io.motors import load_motors, write_motors
from .io.urdf.prolog import TrailingBytesWarning
from .io.urdf.reader import load_urdf
from .model.actuators import ActuationWarning, Actuator
from .model.builder import Builder
from .model.coupled import CoupledModel
from .model.couplings import Coupling, CouplingWarning
from .model.joint_types import JOINT_HELICAL, JOINT_KINDS, JOINT_PRISMATIC, JOINT_REVOLUTE
from .model.model import Model
from .model.motors import (
    ModeError,
    Motor,
    commands_to_torques,
    currents_to_torques,
    holding_limits,
    motors_from_gains,
    torques_to_commands,
    torques_to_currents,
)
from .model.validate import JointLimitWarning

__version__ = "0.1.0"

__all__ = [  # noqa: RUF022 - grouped by topic, not sorted
    # the robot model and where it comes from
    "Model",
    "Builder",
    "load",
    "actuator_efforts",
    "Actuator",
    "ActuationWarning",
    "Coupling",
    "CoupledModel",
    "CouplingWarning",
    "load_urdf",
    "differentiate_log",
    "from_dh",
    "JOINT_KINDS",
    "JOINT_REVOLUTE",
    "JOINT_PRISMATIC",
    "JOINT_HELICAL",
    # the dynamics of a moving robot
    "inverse_dynamics",
    "nonlinear_effects",
    "mass_matrix",
    "dynamics_regressor",
    # the fast path
    "CompiledGravity",
    "fast_path_available",
    "FastPathWarning",
    "JointLimitWarning",
    "TrailingBytesWarning",
    "generate_c",
    # engineering tools
    "base_wrench",
    "torque_envelope",
    "TorqueEnvelope",
    "torque_sweep",
    "TorqueSweep",
    "plot_envelope",
    "plot_sweep",
    # identification
    "identify_payload",
    "PayloadEstimate",
    "identify_robot",
    "RobotIdentification",
    "suggest_poses",
    "tool_wrench",
    "identify_tool",
    "ToolEstimate",
    "IdentificationError",
    "PlausibilityWarning",
    "RigidBody",
    # calibration of a real robot
    "calibrate",
    "Calibration",
    # motors in their own units
    "Motor",
    "load_motors",
    "write_motors",
    "torques_to_currents",
    "currents_to_torques",
    "torques_to_commands",
    "commands_to_torques",
    "holding_limits",
    "motors_from_gains",
    # servos of leader arms: commands in their register units
    "ModeError",
    "Compensator",
    "Friction",
    "Limits",
    "identify_position_gains",
    # the paper's algebra: centroids, dual quaternions, quaternions (w, x, y, z)
    "Centroid",
    "centroid_dq",
    "centroid_compact",
    "centroid_mass",
    "centroid_location",
    "centroid_transform",
    "DQ_IDENTITY",
    "dqmul",
    "dqconj",
    "dqconj_neg_dual",
    "dqfrom_rt",
    "dqrotation",
    "dqtranslation",
    "dqtransform_point",
    "qmul",
    "qconj",
    "qrotate",
    "qrotate_inverse",
    "qfrom_axis_angle",
    "qfrom_rpy",
    "qfrom_matrix",
    "qto_matrix",
    # errors: every one a ValueError
    "DQGravityError",
    "InputError",
    "ModelError",
    "ParseError",
    "UnknownModelError",
    "RobotFileNotFoundError",
    "WriteError",
    "__version__",
]
