"""dqgravity: gravity compensation torques and forces with dual-quaternion centroids.

>>> import dqgravity as dqg
>>> robot = dqg.load("ur5")
>>> tau = robot.gravity_torques([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
"""

from ._errors import DQGravityError, InputError, ModelError, ParseError, UnknownModelError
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
from .analysis.envelope import TorqueEnvelope, torque_envelope
from .analysis.plots import plot_envelope, plot_sweep
from .analysis.sweep import TorqueSweep, torque_sweep
from .fast.codegen import generate_c
from .fast.compiled import CompiledGravity
from .identification import (
    IdentificationError,
    PayloadEstimate,
    RobotIdentification,
    ToolEstimate,
    identify_payload,
    identify_robot,
    identify_tool,
    suggest_poses,
    tool_wrench,
)
from .io.load import load
from .loaders import from_dh, load_urdf
from .model.builder import JOINT_KINDS, Builder
from .model.joint_types import JOINT_HELICAL, JOINT_PRISMATIC, JOINT_REVOLUTE
from .model.model import Model

__version__ = "0.1.0"

__all__ = [
    "DQ_IDENTITY",
    "JOINT_HELICAL",
    "JOINT_KINDS",
    "JOINT_PRISMATIC",
    "JOINT_REVOLUTE",
    "Builder",
    "Centroid",
    "CompiledGravity",
    "DQGravityError",
    "IdentificationError",
    "InputError",
    "Model",
    "ModelError",
    "ParseError",
    "PayloadEstimate",
    "RobotIdentification",
    "ToolEstimate",
    "TorqueEnvelope",
    "TorqueSweep",
    "UnknownModelError",
    "__version__",
    "centroid_compact",
    "centroid_dq",
    "centroid_location",
    "centroid_mass",
    "centroid_transform",
    "dqconj",
    "dqconj_neg_dual",
    "dqfrom_rt",
    "dqmul",
    "dqrotation",
    "dqtransform_point",
    "dqtranslation",
    "from_dh",
    "generate_c",
    "identify_payload",
    "identify_robot",
    "identify_tool",
    "load",
    "load_urdf",
    "plot_envelope",
    "plot_sweep",
    "qconj",
    "qfrom_axis_angle",
    "qfrom_matrix",
    "qfrom_rpy",
    "qmul",
    "qrotate",
    "qrotate_inverse",
    "qto_matrix",
    "suggest_poses",
    "tool_wrench",
    "torque_envelope",
    "torque_sweep",
]
