"""Non-parametric dynamic programming, policy iteration and value baselines."""

from models.npdp._baselines import (
    DSDP,
    KTD,
    LSTD,
    rbf_features,
)
from models.npdp._evaluation import (
    NPDP,
    quadrature_points,
    solve_theta,
)
from models.npdp._grid import (
    FactoredTransition,
    GridTooLargeError,
    grid_transition_matrix,
    sparse_grid_transition,
)
from models.npdp._kernels import (
    KernelSpace,
    normalised_weights,
    sparse_normalised_weights,
)
from models.npdp._linear_gaussian_task import (
    EVALUATION_METRICS,
    LinearGaussianTask,
    error_summary,
    tune_and_evaluate,
    tuning_grids,
    value_errors,
)
from models.npdp._policy_iteration import (
    NPDPPolicyIteration,
)

__all__ = [
    "DSDP",
    "EVALUATION_METRICS",
    "FactoredTransition",
    "GridTooLargeError",
    "KTD",
    "KernelSpace",
    "LSTD",
    "LinearGaussianTask",
    "NPDP",
    "NPDPPolicyIteration",
    "error_summary",
    "grid_transition_matrix",
    "normalised_weights",
    "quadrature_points",
    "rbf_features",
    "solve_theta",
    "sparse_grid_transition",
    "sparse_normalised_weights",
    "tune_and_evaluate",
    "tuning_grids",
    "value_errors",
]
