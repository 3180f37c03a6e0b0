"""The bimanual box task: teacher, demonstrations and phase tracking."""

from diagrams.bimanual._demonstrations import (
    CONTACT_PAIRS,
    Demonstration,
    DemonstrationConfig,
    generate_demonstrations,
    ground_truth_phase,
    run_demonstration,
    touching,
)
from diagrams.bimanual._phase_tracking import (
    add_phase_estimation,
    run_tracked_demonstration,
)
from diagrams.bimanual._teacher import (
    PHASE_NAMES,
    GraspPlan,
    TeacherConfig,
    min_jerk,
    palm_rotation,
    plan_grasp_and_lift,
)

__all__ = [
    "CONTACT_PAIRS",
    "Demonstration",
    "DemonstrationConfig",
    "GraspPlan",
    "PHASE_NAMES",
    "TeacherConfig",
    "add_phase_estimation",
    "generate_demonstrations",
    "ground_truth_phase",
    "min_jerk",
    "palm_rotation",
    "plan_grasp_and_lift",
    "run_demonstration",
    "run_tracked_demonstration",
    "touching",
]
