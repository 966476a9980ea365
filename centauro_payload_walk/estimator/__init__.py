"""CoM estimator of paper Sec. III-B (ROS-free): Kalman filter of the LIPM with a CoM offset, contact forces from
joint torques (eq. 9), stance detection and leg odometry. `ComEstimator` is the entry point."""

from centauro_payload_walk.estimator.com_estimator import ComEstimator
from centauro_payload_walk.estimator.config import PRESETS, EstimatorConfig, default_config
from centauro_payload_walk.estimator.estimate import ComEstimate

__all__ = ["PRESETS", "ComEstimate", "ComEstimator", "EstimatorConfig", "default_config"]
