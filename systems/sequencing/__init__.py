"""Primitive sequencing in a diagram: the DMP trajectory source and the NPDP sequencer."""

from systems.sequencing._dmp_source import (
    DmpTrajectorySource,
)
from systems.sequencing._npdp_sequencer import (
    NpdpSequencer,
    SequencerState,
)

__all__ = [
    "DmpTrajectorySource",
    "NpdpSequencer",
    "SequencerState",
]
