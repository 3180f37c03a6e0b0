"""Names for a fitted phase model's phases, read from the model itself.

A phase model's phase indices are arbitrary: they differ from fit to fit. What a phase *is* can
be read from the model: the contact flags of the state are level columns (each phase predicts
them by a constant), so each phase's predicted flags give its contact pattern. On the sensed
state the levels are the palms' tactile areas and a lift indicator (high when the box is off the
table): a level above one half counts as "on", and the lift indicator is read inverted
(``off_table_cue``). The pattern names the phase ("left": the left hand touches the box, the box
is on the table; "lifted": both hands touch, the box is off the table, ...). Nothing here reads
ground-truth labels.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["PATTERN_NAMES", "phase_contact_patterns", "phase_names"]

#: contact pattern (left hand-box, right hand-box, box-table) -> phase name
PATTERN_NAMES = {
    (False, False, True): "none",
    (True, False, True): "left",
    (False, True, True): "right",
    (True, True, True): "both",
    (True, True, False): "lifted",
}


def phase_contact_patterns(model, contact_columns: Sequence[int],
                           off_table_cue: bool = False) -> np.ndarray:
    """Each phase's predicted contact flags, shape (K, len(contact_columns)), bool.

    Parameters
    ----------
    model : STARHMM
        Fitted with ``contact_columns`` among its level columns (each phase predicts a level
        column by its constant term alone).
    contact_columns : sequence of int
        State columns of the contact flags (0/1), e.g. ``models.phase.CONTACT_COLUMNS``, or of
        contact levels (e.g. ``models.phase.SENSED_LEVEL_COLUMNS``: tactile areas in units of
        10 cm^2 and the lift indicator); a level above 0.5 is a contact.
    off_table_cue : bool
        The last column is high when the box is off the table: its flag is inverted, so that
        the last flag always means "the box rests on the table".

    Raises
    ------
    ValueError
        If the model is not fitted or a contact column is not one of its level columns.
    """
    if not hasattr(model, "dynamics_"):
        raise ValueError("model is not fitted: call fit first")
    cols = [int(c) for c in contact_columns]
    levels = set(int(c) for c in getattr(model, "level_columns_", ()))
    missing = [c for c in cols if c not in levels]
    if missing:
        raise ValueError(f"contact_columns {missing} are not level columns of the model "
                         f"(its level columns are {sorted(levels)})")
    flags = model.dynamics_[:, cols, -1] > 0.5
    if off_table_cue:
        flags[:, -1] = ~flags[:, -1]
    return flags


def phase_names(model, contact_columns: Sequence[int], off_table_cue: bool = False
                ) -> list[str]:
    """A name per phase from its contact pattern (:data:`PATTERN_NAMES`), unique.

    A pattern with no name becomes ``"phase<k>"``; a name that two phases share gets the phase
    index appended to the second one. ``contact_columns`` and ``off_table_cue`` as
    :func:`phase_contact_patterns`.
    """
    names: list[str] = []
    for k, pattern in enumerate(phase_contact_patterns(model, contact_columns, off_table_cue)):
        name = PATTERN_NAMES.get(tuple(bool(p) for p in pattern), f"phase{k}")
        names.append(name if name not in names else f"{name}{k}")
    return names
