"""Named DMP primitives for the hands, learned from demonstrations (pure numpy; no pydrake).

A :class:`Primitive` is a fitted :class:`models.dmp.DMP` over the positions of one or more hands
(3 dimensions per hand, in order), expressed in the object frame (relative to the object pose)
or in the world frame, with the hands' orientation either held or played by one
:class:`models.dmp.OrientationDMP` per hand. :class:`Demonstration` holds one
recorded movement (world-frame palm poses and the object pose). A library of primitives is
stored in one ``.npz`` file by :func:`save_primitives` (models.persistence, no pickle).
``systems.sequencing.DmpTrajectorySource`` plays them in a Drake diagram.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from models.dmp._discrete import DMP
from models.dmp._orientation import OrientationDMP
from models.dmp._task_frame import quat_conjugate, quat_multiply, quat_to_matrix, to_frame
from models.persistence import load_model, save_model
from models.validation import check_array, check_positive

__all__ = ["FRAMES", "Demonstration", "Primitive", "load_primitives", "save_primitives"]

FRAMES = ("object", "world")


@dataclass
class Demonstration:
    """One demonstrated movement.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Strictly increasing times, seconds.
    hand_poses : dict of str to ndarray, shape (T, 7)
        Palm pose of each moving hand, world frame.
    object_pose : ndarray, shape (7,), optional
        Object pose during the demonstration (needed for object-frame primitives).
    """

    t: np.ndarray
    hand_poses: Mapping[str, np.ndarray]
    object_pose: np.ndarray | None = None


@dataclass
class Primitive:
    """A named DMP over the positions of one or more hands (3 dimensions per hand, in order).

    Attributes
    ----------
    name : str
    dmp : DMP
        Fitted, ``n_dims == 3 * len(hands)``; its goal is expressed in ``frame``.
    hands : tuple of str
    frame : {"object", "world"}
    orientation : dict of str to OrientationDMP, optional
        Orientation DMP per hand (in ``frame``); hands without one hold their start orientation.
    tau : float
        Temporal scaling (2 = twice as slow as demonstrated).
    """

    name: str
    dmp: DMP
    hands: tuple[str, ...]
    frame: str = "object"
    orientation: dict[str, OrientationDMP] = field(default_factory=dict)
    tau: float = 1.0

    def __post_init__(self) -> None:
        self.hands = tuple(self.hands)
        if self.frame not in FRAMES:
            raise ValueError(f"Primitive {self.name!r}: frame must be one of {FRAMES}, got "
                             f"{self.frame!r}")  # fmt: skip
        if not hasattr(self.dmp, "weights_"):
            raise ValueError(f"Primitive {self.name!r}: dmp is not fitted")
        if self.dmp.n_dims != 3 * len(self.hands):
            raise ValueError(f"Primitive {self.name!r}: dmp has {self.dmp.n_dims} dimensions, "
                             f"expected 3 per hand = {3 * len(self.hands)}")  # fmt: skip
        unknown = set(self.orientation) - set(self.hands)
        if unknown:
            raise ValueError(f"Primitive {self.name!r}: orientation DMPs for hands "
                             f"{sorted(unknown)} that the primitive does not move")  # fmt: skip
        check_positive(self.tau, "tau")

    @property
    def duration(self) -> float:
        """Movement time in seconds, ``tau * dmp.duration_``."""
        return self.tau * self.dmp.duration_

    @classmethod
    def learn(
        cls,
        name: str,
        demonstrations: Demonstration | Sequence[Demonstration],
        *,
        frame: str = "object",
        orientation: str = "hold",
        n_basis: int = 30,
        tau: float = 1.0,
        **dmp_kwargs: object,
    ) -> Primitive:
        """Fit a primitive from one or several demonstrations of the same hands.

        Parameters
        ----------
        name : str
        demonstrations : Demonstration or sequence of Demonstration
        frame : {"object", "world"}
            ``"object"`` expresses positions (and orientations) relative to each demonstration's
            ``object_pose``.
        orientation : {"hold", "dmp"}
            Hold the start orientation, or learn an orientation DMP per hand.
        n_basis : int
        tau : float
        **dmp_kwargs
            Passed to :class:`models.dmp.DMP` (e.g. ``amplitude_rule``). The default attractor
            here is ``"minimum_jerk"``: from a start far from the demonstrated one the hand then
            follows a minimum-jerk reach plus the demonstrated deviation, instead of the fast
            spring response of the fixed goal attractor.
        """
        dmp_kwargs.setdefault("attractor", "minimum_jerk")
        demos = [demonstrations] if isinstance(demonstrations, Demonstration) else list(
            demonstrations
        )
        if not demos:
            raise ValueError("demonstrations must hold at least one Demonstration")
        if frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
        if orientation not in ("hold", "dmp"):
            raise ValueError(f"orientation must be 'hold' or 'dmp', got {orientation!r}")
        hands = tuple(demos[0].hand_poses)
        ts, Ys, Qs = [], [], {h: [] for h in hands}
        for k, demo in enumerate(demos):
            if tuple(demo.hand_poses) != hands:
                raise ValueError(f"demonstrations[{k}] moves hands {tuple(demo.hand_poses)}, "
                                 f"expected {hands}")  # fmt: skip
            t = check_array(demo.t, f"demonstrations[{k}].t", shape=(None,))
            X_WO = None
            if frame == "object":
                if demo.object_pose is None:
                    raise ValueError(f"demonstrations[{k}] has no object_pose (frame='object')")
                X_WO = check_array(demo.object_pose, f"demonstrations[{k}].object_pose",
                                   shape=(7,))  # fmt: skip
                X_WO = np.concatenate([X_WO[:3], X_WO[3:] / np.linalg.norm(X_WO[3:])])
            cols = []
            for h in hands:
                P = check_array(demo.hand_poses[h], f"demonstrations[{k}].hand_poses[{h!r}]",
                                shape=(len(t), 7))  # fmt: skip
                q = P[:, 3:] / np.linalg.norm(P[:, 3:], axis=1, keepdims=True)
                if X_WO is not None:
                    cols.append(to_frame(P[:, :3], quat_to_matrix(X_WO[3:]), X_WO[:3]))
                    q = quat_multiply(quat_conjugate(X_WO[3:]), q)
                else:
                    cols.append(P[:, :3])
                Qs[h].append(q)
            ts.append(t)
            Ys.append(np.concatenate(cols, axis=1))
        dmp = DMP(3 * len(hands), n_basis=n_basis, **dmp_kwargs).fit(ts, Ys)
        orient = {}
        if orientation == "dmp":
            if len(demos) > 1:
                raise ValueError("orientation='dmp' is learned from a single demonstration")
            orient = {h: OrientationDMP(n_basis=n_basis).fit(ts[0], Qs[h][0]) for h in hands}
        return cls(name, dmp, hands, frame, orient, tau)


def save_primitives(path: str | Path, primitives: Sequence[Primitive]) -> Path:
    """Write a primitive library to one ``.npz`` file (models.persistence, no pickle)."""
    arrays, entries = {}, []
    for k, prim in enumerate(primitives):
        dmp_arrays, dmp_meta = prim.dmp.to_arrays()
        arrays.update({f"{k}.dmp.{key}": v for key, v in dmp_arrays.items()})
        orient = {}
        for hand, odmp in prim.orientation.items():
            o_arrays, orient[hand] = odmp.to_arrays()
            arrays.update({f"{k}.orientation.{hand}.{key}": v for key, v in o_arrays.items()})
        entries.append({"name": prim.name, "hands": list(prim.hands), "frame": prim.frame,
                        "tau": prim.tau, "dmp": dmp_meta, "orientation": orient})  # fmt: skip
    return save_model(path, "DmpPrimitiveLibrary", 1, arrays, {"primitives": entries})


def load_primitives(path: str | Path) -> list[Primitive]:
    """Read a library written by :func:`save_primitives`."""
    arrays, meta = load_model(path, "DmpPrimitiveLibrary", 1)
    prims = []
    for k, entry in enumerate(meta["primitives"]):
        prefix = f"{k}.dmp."
        dmp = DMP.from_arrays({key[len(prefix):]: v for key, v in arrays.items()
                               if key.startswith(prefix)}, entry["dmp"])  # fmt: skip
        orient = {}
        for hand, o_meta in entry["orientation"].items():
            prefix = f"{k}.orientation.{hand}."
            orient[hand] = OrientationDMP.from_arrays(
                {key[len(prefix):]: v for key, v in arrays.items() if key.startswith(prefix)},
                o_meta,
            )
        prims.append(Primitive(entry["name"], dmp, tuple(entry["hands"]), entry["frame"], orient,
                               entry["tau"]))  # fmt: skip
    return prims
