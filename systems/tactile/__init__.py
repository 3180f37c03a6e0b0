"""Dynamic tactile sensing: vibration sensors and the material classifier."""

from systems.tactile._classifier import (
    TactileClassifier,
)
from systems.tactile._linear_vibration_sensor import (
    linear_sensor_matrices,
    make_linear_vibration_sensor,
    make_vibration_sensor,
)
from systems.tactile._motion_vibration import MotionVibration
from systems.tactile._vibration_sensor import (
    RobotNoise,
    SensorParameters,
    VibrationSensor,
    discrete_sensor_matrix,
    frequency_response,
    hum_phases,
    robot_hum,
    sensor_state_space,
    simulate_sensor,
)

__all__ = [
    "MotionVibration",
    "RobotNoise",
    "SensorParameters",
    "TactileClassifier",
    "VibrationSensor",
    "discrete_sensor_matrix",
    "frequency_response",
    "hum_phases",
    "linear_sensor_matrices",
    "make_linear_vibration_sensor",
    "make_vibration_sensor",
    "robot_hum",
    "sensor_state_space",
    "simulate_sensor",
]
