"""Dynamic movement primitives: DMPs, task frames, libraries, retiming and REPS."""

from models.dmp._core import (
    AMPLITUDE_RULES,
    ATTRACTORS,
    DmpGains,
    amplitude,
    basis_features,
    check_demonstration,
    make_basis,
    minimum_jerk,
    reference_profile,
    ridge_weights,
)
from models.dmp._discrete import (
    DMP,
)
from models.dmp._integration import (
    dmp_step,
    integrate_batch,
    transition_matrices,
)
from models.dmp._library import (
    FRAMES,
    Demonstration,
    Primitive,
    load_primitives,
    save_primitives,
)
from models.dmp._orientation import (
    OrientationDMP,
    orientation_step,
)
from models.dmp._policy_search import (
    EpisodicREPS,
    reps_weights,
)
from models.dmp._retiming import (
    RetimedPath,
    RetimingError,
    joint_limits_from_plant,
    retime_joint_path,
)
from models.dmp._task_frame import (
    approach_frame,
    from_frame,
    pose_compose,
    pose_inverse,
    quat_conjugate,
    quat_exp,
    quat_from_matrix,
    quat_log,
    quat_multiply,
    quat_to_matrix,
    quat_to_matrix_unchecked,
    to_frame,
)
from models.dmp._via_point_task import (
    ViaPointTask,
)

__all__ = [
    "AMPLITUDE_RULES",
    "ATTRACTORS",
    "DMP",
    "Demonstration",
    "DmpGains",
    "EpisodicREPS",
    "FRAMES",
    "OrientationDMP",
    "Primitive",
    "RetimedPath",
    "RetimingError",
    "ViaPointTask",
    "amplitude",
    "approach_frame",
    "basis_features",
    "check_demonstration",
    "dmp_step",
    "from_frame",
    "integrate_batch",
    "joint_limits_from_plant",
    "load_primitives",
    "make_basis",
    "minimum_jerk",
    "orientation_step",
    "pose_compose",
    "pose_inverse",
    "quat_conjugate",
    "quat_exp",
    "quat_from_matrix",
    "quat_log",
    "quat_multiply",
    "quat_to_matrix",
    "quat_to_matrix_unchecked",
    "reference_profile",
    "reps_weights",
    "retime_joint_path",
    "ridge_weights",
    "save_primitives",
    "to_frame",
    "transition_matrices",
]
