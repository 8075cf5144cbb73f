"""Identification: centroids from measured joint efforts and from force-torque sensors.

The paper leaves "calculation of centroid from joint forces and torques" to future work.
With the centroid ``C = m + eps m c`` (eq. 15) it is linear least squares:

* :mod:`.payload`: :func:`identify_payload`, a payload's centroid on one link (4 unknowns);
* :mod:`.robot`: :func:`identify_robot`, every identifiable (base) combination of all link
  centroids;
* :mod:`.poses`: :func:`suggest_poses`, poses that make either problem well conditioned;
* :mod:`.sensor`: :func:`tool_wrench` and :func:`identify_tool`, a tool on a force-torque
  sensor with the sensor's force and torque bias;
* :mod:`.calibration`: :func:`calibrate`, a real robot's link centroids, drive gains,
  offsets and friction from its own signals, the corrected model physically consistent
  (:mod:`.consistent`), in stages: :mod:`.problem` (the inputs and the parameters
  fitted), :mod:`.linear` (the linear problem), :mod:`.drives` (the fit in signal units),
  the data reduced by :mod:`.reduced`;
* :mod:`.plausibility`: the checks that warn when a fit cannot be trusted;
* :mod:`.leastsq`: the weighted fits, conditioning and uncertainty they share.
"""

from .calibration import Calibration, LinkChange, calibrate
from .leastsq import MAX_CONDITION, IdentificationError
from .payload import PayloadEstimate, identify_payload
from .plausibility import PlausibilityWarning
from .poses import suggest_poses
from .robot import RobotIdentification, identify_robot
from .sensor import ToolEstimate, identify_tool, tool_wrench

__all__ = [
    "MAX_CONDITION",
    "Calibration",
    "IdentificationError",
    "LinkChange",
    "PayloadEstimate",
    "PlausibilityWarning",
    "RobotIdentification",
    "ToolEstimate",
    "calibrate",
    "identify_payload",
    "identify_robot",
    "identify_tool",
    "suggest_poses",
    "tool_wrench",
]
