"""Robot-agnostic QP estimator of foot contact wrenches and sole-corner normal forces
from an IMU and joint encoders (Hashlamon & Erbatur 2013, with corrected maths).

Quick start::

    robot = RobotDescription.from_mujoco(model, root_joint="root", joint_names=names,
                                         imu_site="imu", foot_sites=("right_sole", "left_sole"),
                                         contact_points_in_foot=points, friction=0.8)
    est = ContactForceEstimator(robot, EstimatorConfig.preset("paper"))
    estimate = est.update(Sample(accelerometer=a, gyro=w, joint_pos=q, contact=c, dt_s=1e-3))
"""

from .batch import EstimateBatch
from .config import PRESETS, EstimatorConfig
from .errors import (
    ConfigError,
    EstimatorError,
    EstimatorWarning,
    MissingInputError,
    ShapeError,
)
from .orientation import MahonyFilter
from .pipeline import ContactForceEstimator
from .robot import FootFrame, FootKinematics, Kinematics, MujocoKinematics, RobotDescription
from .sample import (
    Estimate,
    Sample,
    SampleLog,
    load_estimates,
    load_samples,
    save_estimates,
    save_samples,
)

__all__ = [
    "PRESETS",
    "ConfigError",
    "MissingInputError",
    "ContactForceEstimator",
    "Estimate",
    "EstimateBatch",
    "EstimatorConfig",
    "EstimatorError",
    "EstimatorWarning",
    "FootFrame",
    "FootKinematics",
    "Kinematics",
    "MahonyFilter",
    "MujocoKinematics",
    "RobotDescription",
    "Sample",
    "SampleLog",
    "ShapeError",
    "load_estimates",
    "load_samples",
    "save_estimates",
    "save_samples",
]
