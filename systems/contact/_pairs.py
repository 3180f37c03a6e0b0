"""Contact pairs: which bodies a contact distribution pools, and in which frame.

A :class:`ContactPair` names two groups of bodies (plain or ``"model::body"`` names);
:func:`resolve_body` finds a body of a ``MultibodyPlant`` by such a name, with an error naming it
when it is unknown or ambiguous; :func:`points_in_frame` expresses world points in a pair's frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

__all__ = ["ContactPair", "points_in_frame", "resolve_body"]

WORLD_FRAME = "world"


@dataclass(frozen=True)
class ContactPair:
    """One pair of bodies whose contact is summarised.

    Attributes
    ----------
    name : str
        Pair name; the output port is ``contact.<name>`` (e.g. ``left_hand.box``).
    body_a, body_b : str or tuple of str
        Body names, either plain (must be unique in the plant) or scoped ``"model::body"``; a tuple
        makes one side a group of bodies (e.g. a hand's palm and fingers), whose contacts with the
        other side are pooled.
    frame : str or None
        Frame of the mean and covariance: ``None`` for the frame of ``body_b`` (its first body),
        ``"world"``, or a body name.
    """

    name: str
    body_a: str | tuple[str, ...]
    body_b: str | tuple[str, ...]
    frame: str | None = None


def resolve_body(plant: MultibodyPlant, name: str, what: str = "body"):
    """Return the body called ``name`` (plain or ``"model::body"``).

    Parameters
    ----------
    plant : MultibodyPlant
        The plant holding the body.
    name : str
        A body name unique in the plant, or ``"model_instance::body"``.
    what : str
        What the name is for, at the start of the error message (e.g. ``"pair 'x' body_a"``).

    Returns
    -------
    RigidBody

    Raises
    ------
    ValueError
        Naming ``name`` when no body, or more than one body (in several model instances), has it.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"{what} must be a non-empty body name, got {name!r}")
    if "::" in name:
        model_name, body_name = name.rsplit("::", 1)
        if not plant.HasModelInstanceNamed(model_name):
            raise ValueError(f"{what}: unknown model instance {model_name!r} in {name!r}")
        model = plant.GetModelInstanceByName(model_name)
        if not plant.HasBodyNamed(body_name, model):
            raise ValueError(f"{what}: unknown body {name!r}")
        return plant.GetBodyByName(body_name, model)
    matches = [
        plant.get_body(BodyIndex(i))
        for i in range(plant.num_bodies())
        if plant.get_body(BodyIndex(i)).name() == name
    ]
    if not matches:
        raise ValueError(f"{what}: unknown body {name!r} (no body of the plant has this name)")
    if len(matches) > 1:
        raise ValueError(
            f"{what}: body name {name!r} is ambiguous (in {len(matches)} model instances); "
            "use 'model::body'"
        )
    return matches[0]


def _resolve_side(plant: MultibodyPlant, names: str | Sequence[str], what: str) -> list:
    """Resolve one side of a pair (a body name or a non-empty tuple of names) to bodies."""
    if isinstance(names, str):
        return [resolve_body(plant, names, what)]
    names = list(names)
    if not names:
        raise ValueError(f"{what} must name at least one body")
    return [resolve_body(plant, name, what) for name in names]


def points_in_frame(p_W: np.ndarray, X_WF) -> np.ndarray:
    """Express world points in frame F of pose ``X_WF``.

    Row-wise ``p_F = R_WF' (p_W - p_WF)``: one matrix product for all points.

    Parameters
    ----------
    p_W : ndarray, shape (F, 3)
        Points in the world frame (m).
    X_WF : RigidTransform
        Pose of frame F in the world.

    Returns
    -------
    ndarray, shape (F, 3)
        The points in frame F (m).

    Examples
    --------
    >>> import numpy as np
    >>> from pydrake.math import RigidTransform
    >>> from systems.contact import points_in_frame
    >>> points_in_frame(np.array([[1.0, 2.0, 3.0]]), RigidTransform([1.0, 0.0, 0.0]))
    array([[0., 2., 3.]])
    """
    return (p_W - X_WF.translation()) @ X_WF.rotation().matrix()
