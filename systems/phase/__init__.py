"""Phase estimation in a diagram: the STARHMM forward filter and the state features it reads."""

from systems.phase._action_features import (
    PhaseActionFeatures,
)
from systems.phase._estimator import (
    PhaseEstimator,
)
from systems.phase._sensed_state import (
    SensedPhaseState,
)
from systems.phase._state_features import (
    PhaseStateFeatures,
)

__all__ = [
    "PhaseActionFeatures",
    "PhaseEstimator",
    "PhaseStateFeatures",
    "SensedPhaseState",
]
