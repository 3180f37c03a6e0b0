"""``DmpTrajectorySource``: plays a library of named DMP primitives as desired hand poses.

Ports (docs/ports.md). Inputs: ``primitive.index`` (1), ``primitive.trigger`` (1, a counter: the
indexed primitive starts whenever it changes), ``object.pose`` (7) and ``<hand>.pose`` (7, the
measured palm pose) per hand. Outputs: ``<hand>.pose_desired`` (7), ``<hand>.velocity_desired``
(6: angular then translational, world frame), ``<hand>.acceleration_desired`` (6, same order: the
DMP's acceleration, and for orientation DMPs the backward difference of the angular velocity over
one control period), ``primitive.phase`` (1, the canonical variable x) and ``primitive.done`` (1).

Behaviour, all of it held in the Context's discrete state and advanced by one periodic update
every ``control_period`` seconds (plus the same update at initialisation):

- Before any trigger the desired pose of each hand is its measured pose at the first update.
- When the trigger changes and the index names a primitive, that primitive starts *from the
  measured pose* of its hands, with the current desired velocity as initial velocity (so a
  re-trigger mid-run, of the same or another primitive, is continuous in velocity). Its goal
  is fixed in its frame: ``"object"`` (relative to ``object.pose``, read at every update, so the
  goal follows the object) or ``"world"``. Orientation is either held at the measured orientation
  at the start, or played by one orientation DMP per hand (in the same frame).
- A running primitive is integrated with :func:`models.dmp.dmp_step`; hands the primitive does
  not move hold their desired pose. ``primitive.done`` is 0 while a primitive runs and 1 otherwise
  (before the first trigger, after a primitive's movement time ``tau * duration`` and after a
  stop); after the end every hand holds its last desired pose with zero velocity.
- A trigger with a negative index stops the running primitive (hold). An index beyond the
  library raises ``ValueError`` during the simulation.

Outputs are computed from the state only (no direct feedthrough), so the source can close a loop
with the station's measured poses without an algebraic loop. Unconnected inputs: ``object.pose``
reads as the identity (object frame = world frame), ``primitive.index`` as -1 and
``primitive.trigger`` as 0; the ``<hand>.pose`` inputs are required.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from models.dmp import (
    Demonstration,
    Primitive,
    dmp_step,
    from_frame,
    load_primitives,
    orientation_step,
    quat_conjugate,
    quat_multiply,
    save_primitives,
    to_frame,
)
from models.validation import check_array, check_positive

__all__ = ["DmpTrajectorySource"]

_H_INIT, _H_RUN, _H_INDEX, _H_TRIGGER, _H_T, _H_X = range(6)
_HEADER = 6
_HAND = 19  # per hand: pose (7), velocity (6: angular, linear), acceleration (6)


def _rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of one unit quaternion (w, x, y, z): a scalar fast path for the update."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


class DmpTrajectorySource(LeafSystem):
    """Plays named DMP primitives as desired hand poses (module docstring for the behaviour).

    Parameters
    ----------
    primitives : sequence of Primitive
        The library; ``primitive.index`` i plays ``primitives[i]``.
    hand_names : sequence of str
        Hands with ports, default ``("left_hand", "right_hand")``.
    control_period : float
        Update period in seconds.
    name : str
        System name.
    initial_poses : dict of str to ndarray, shape (7,), optional
        Desired poses output before the initialisation event reads the measured ones.
    """

    def __init__(
        self,
        primitives: Sequence[Primitive],
        hand_names: Sequence[str] = ("left_hand", "right_hand"),
        control_period: float = 0.01,
        name: str = "dmp_source",
        initial_poses: Mapping[str, np.ndarray] | None = None,
    ) -> None:
        super().__init__()
        self._primitives = list(primitives)
        self._hands = tuple(hand_names)
        self._period = float(check_positive(control_period, "control_period"))
        if not self._primitives:
            raise ValueError("primitives must hold at least one Primitive")
        names = [p.name for p in self._primitives]
        if len(set(names)) != len(names):
            raise ValueError(f"primitive names must be unique, got {names}")
        if len(set(self._hands)) != len(self._hands) or not self._hands:
            raise ValueError(f"hand_names must be unique and non-empty, got {hand_names}")
        for p in self._primitives:
            missing = set(p.hands) - set(self._hands)
            if missing:
                raise ValueError(f"primitive {p.name!r} moves hands {sorted(missing)} that are "
                                 f"not in hand_names {self._hands}")  # fmt: skip
        self.set_name(name)
        H = len(self._hands)
        self._n_max = 3 * H
        # state layout: header | per hand pose, velocity and acceleration desired (19) |
        # y, z, y0 (3 per hand each) | per hand orientation q (4), eta (3)
        self._o_hand = _HEADER
        self._o_y = self._o_hand + _HAND * H
        self._o_z = self._o_y + self._n_max
        self._o_y0 = self._o_z + self._n_max
        self._o_q = self._o_y0 + self._n_max
        size = self._o_q + 7 * H
        initial = np.zeros(size)
        initial[_H_INDEX] = -1.0
        initial[_H_X] = 1.0
        unknown = set(initial_poses or {}) - set(self._hands)
        if unknown:
            raise ValueError(f"initial_poses names hands {sorted(unknown)} not in hand_names")
        for i, h in enumerate(self._hands):
            o = self._o_hand + _HAND * i
            if initial_poses and h in initial_poses:
                pose = check_array(initial_poses[h], f"initial_poses[{h!r}]", shape=(7,))
                initial[o : o + 7] = np.concatenate([pose[:3], pose[3:] / np.linalg.norm(pose[3:])])
            else:
                initial[o + 3] = 1.0  # identity until the initialisation reads the measured pose
            initial[self._o_q + 7 * i] = 1.0
        self._state_index = self.DeclareDiscreteState(initial)

        self._in_index = self.DeclareVectorInputPort("primitive.index", 1)
        self._in_trigger = self.DeclareVectorInputPort("primitive.trigger", 1)
        self._in_object = self.DeclareVectorInputPort("object.pose", 7)
        self._in_hands = [self.DeclareVectorInputPort(f"{h}.pose", 7) for h in self._hands]
        for i, h in enumerate(self._hands):
            o = self._o_hand + _HAND * i
            self._declare_slice_output(f"{h}.pose_desired", o, 7)
            self._declare_slice_output(f"{h}.velocity_desired", o + 7, 6)
            self._declare_slice_output(f"{h}.acceleration_desired", o + 13, 6)
        self._declare_slice_output("primitive.phase", _H_X, 1)
        self.DeclareVectorOutputPort("primitive.done", 1, self._calc_done,
                                     {self.discrete_state_ticket(self._state_index)})  # fmt: skip
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)

    # ------------------------------------------------------------------ helpers
    @property
    def primitive_names(self) -> tuple[str, ...]:
        """Names of the library's primitives, in index order."""
        return tuple(p.name for p in self._primitives)

    @property
    def control_period(self) -> float:
        """Update period in seconds."""
        return self._period

    def primitive_index(self, name: str) -> int:
        """Index of the primitive called ``name`` (the value for ``primitive.index``)."""
        try:
            return self.primitive_names.index(name)
        except ValueError:
            raise ValueError(
                f"unknown primitive name {name!r}; the library holds {list(self.primitive_names)}"
            ) from None

    def primitive(self, name: str) -> Primitive:
        """The primitive called ``name``."""
        return self._primitives[self.primitive_index(name)]

    @classmethod
    def from_demonstrations(
        cls,
        demonstrations: Mapping[str, Demonstration | Sequence[Demonstration]],
        hand_names: Sequence[str] = ("left_hand", "right_hand"),
        *,
        control_period: float = 0.01,
        frame: str = "object",
        orientation: str = "hold",
        n_basis: int = 30,
        name: str = "dmp_source",
        **dmp_kwargs: object,
    ) -> DmpTrajectorySource:
        """Learn one primitive per entry of ``{name: demonstration(s)}`` and build the source."""
        prims = [
            Primitive.learn(n, d, frame=frame, orientation=orientation, n_basis=n_basis,
                            **dmp_kwargs)  # fmt: skip
            for n, d in demonstrations.items()
        ]
        return cls(prims, hand_names, control_period, name)

    def save(self, path: str | Path) -> Path:
        """Write the primitive library to ``path`` (see :func:`save_primitives`)."""
        return save_primitives(path, self._primitives)

    @classmethod
    def load(
        cls,
        path: str | Path,
        hand_names: Sequence[str] = ("left_hand", "right_hand"),
        control_period: float = 0.01,
        name: str = "dmp_source",
        initial_poses: Mapping[str, np.ndarray] | None = None,
    ) -> DmpTrajectorySource:
        """Build a source from a library written by :meth:`save`."""
        return cls(load_primitives(path), hand_names, control_period, name, initial_poses)

    def _declare_slice_output(self, port_name: str, start: int, size: int) -> None:
        def calc(context, output: BasicVector) -> None:
            output.SetFromVector(context.get_discrete_state(self._state_index).value()[
                start : start + size])  # fmt: skip

        self.DeclareVectorOutputPort(port_name, size, calc,
                                     {self.discrete_state_ticket(self._state_index)})  # fmt: skip

    def _calc_done(self, context, output: BasicVector) -> None:
        running = context.get_discrete_state(self._state_index).value()[_H_RUN]
        output.SetAtIndex(0, 0.0 if running > 0.5 else 1.0)

    def _object_pose(self, context) -> np.ndarray:
        if not self._in_object.HasValue(context):
            return np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        X = np.array(self._in_object.Eval(context), dtype=float)
        norm = np.sqrt(X[3:] @ X[3:])
        if not (np.all(np.isfinite(X)) and norm > 1e-9):
            raise ValueError(f"{self.get_name()}: object.pose is invalid (NaN/inf or a zero "
                             f"quaternion): {X}")  # fmt: skip
        X[3:] /= norm
        return X

    def _frame(self, context, prim: Primitive) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """Object pose (None for a world-frame primitive), rotation and origin of its frame."""
        if prim.frame == "world":
            return None, np.eye(3), np.zeros(3)
        X_WO = self._object_pose(context)
        return X_WO, _rotation(X_WO[3:]), X_WO[:3]

    # ------------------------------------------------------------------- update
    def _hold_measured(self, context, s: np.ndarray) -> list:
        measured = []
        for i in range(len(self._hands)):
            measured.append(self._measured(context, i))
            o = self._o_hand + _HAND * i
            s[o : o + 7] = measured[i]
            s[o + 7 : o + _HAND] = 0.0
        s[_H_INIT] = 1.0
        return measured

    def _initialize(self, context, discrete_state) -> None:
        """At initialisation: hold the measured poses (triggers are read by the periodic update)."""
        s = context.get_discrete_state(self._state_index).value().copy()
        if s[_H_INIT] < 0.5:
            self._hold_measured(context, s)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(s)

    def _update(self, context, discrete_state) -> None:
        """Periodic update: react to a trigger change (start/stop), else advance the primitive.

        A primitive started at update k outputs its start pose until update k + 1, so the
        output at ``t_k + m * control_period`` is the DMP state after m steps.
        """
        s = context.get_discrete_state(self._state_index).value().copy()
        measured = [None] * len(self._hands)
        if s[_H_INIT] < 0.5:  # first update: hold the measured poses
            measured = self._hold_measured(context, s)
        trigger = self._in_trigger.Eval(context)[0] if self._in_trigger.HasValue(context) else 0.0
        if trigger != s[_H_TRIGGER]:
            s[_H_TRIGGER] = trigger
            index = int(round(self._in_index.Eval(context)[0])) if self._in_index.HasValue(
                context) else -1  # fmt: skip
            if index >= len(self._primitives):
                raise ValueError(
                    f"{self.get_name()}: primitive.index {index} is out of range; the library "
                    f"holds {len(self._primitives)} primitives {list(self.primitive_names)}"
                )
            if index < 0:
                self._stop(s)
            else:
                self._start(context, s, index, measured)
        elif s[_H_RUN] > 0.5:
            self._advance(context, s)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(s)

    def _measured(self, context, i: int) -> np.ndarray:
        port = self._in_hands[i]
        if not port.HasValue(context):
            raise ValueError(f"{self.get_name()}: input {self._hands[i]}.pose is not connected")
        pose = np.array(port.Eval(context), dtype=float)
        norm = np.linalg.norm(pose[3:])
        if not np.all(np.isfinite(pose)) or norm < 1e-9:
            raise ValueError(f"{self.get_name()}: {self._hands[i]}.pose is invalid: {pose}")
        pose[3:] /= norm
        return pose

    def _stop(self, s: np.ndarray) -> None:
        s[_H_RUN] = 0.0
        for i in range(len(self._hands)):
            o = self._o_hand + _HAND * i
            s[o + 7 : o + _HAND] = 0.0

    def _start(self, context, s: np.ndarray, index: int, measured: list) -> None:
        prim = self._primitives[index]
        X_WO, R, origin = self._frame(context, prim)
        n = prim.dmp.n_dims
        T = prim.duration
        for j, h in enumerate(prim.hands):
            i = self._hands.index(h)
            pose = measured[i] if measured[i] is not None else self._measured(context, i)
            o = self._o_hand + _HAND * i
            v_W = s[o + 10 : o + 13] if s[_H_RUN] > 0.5 else np.zeros(3)
            s[self._o_y + 3 * j : self._o_y + 3 * j + 3] = to_frame(pose[:3], R, origin)
            s[self._o_z + 3 * j : self._o_z + 3 * j + 3] = T * (v_W @ R)
            q_start = pose[3:]
            if prim.frame == "object":
                q_start = quat_multiply(quat_conjugate(X_WO[3:]), q_start)
            oq = self._o_q + 7 * i
            s[oq : oq + 4] = q_start
            w_W = s[o + 7 : o + 10] if s[_H_RUN] > 0.5 else np.zeros(3)
            s[oq + 4 : oq + 7] = T * (w_W @ R) if h in prim.orientation else 0.0
            s[o : o + 7] = pose  # output the start pose until the next update
            if h not in prim.orientation:  # hold the measured orientation (world frame)
                s[o + 7 : o + 10] = 0.0
                s[o + 13 : o + 16] = 0.0
        s[self._o_y0 : self._o_y0 + n] = s[self._o_y : self._o_y + n]
        s[_H_RUN] = 1.0
        s[_H_INDEX] = index
        s[_H_T] = 0.0
        s[_H_X] = 1.0

    def _advance(self, context, s: np.ndarray) -> None:
        prim = self._primitives[int(s[_H_INDEX])]
        dmp = prim.dmp
        n = dmp.n_dims
        T = prim.duration
        dt = self._period
        y0 = s[self._o_y0 : self._o_y0 + n]
        amp = dmp.amplitude(y0, dmp.goal_)
        y, z, x_new, yd, ydd = dmp_step(
            s[self._o_y : self._o_y + n], s[self._o_z : self._o_z + n], s[_H_X], dmp.goal_, amp,
            dmp.weights_, dmp.centers_, dmp.widths_, dmp.gains_, T, dt, y0, dmp.attractor,
        )  # fmt: skip
        s[self._o_y : self._o_y + n] = y
        s[self._o_z : self._o_z + n] = z
        X_WO, R, origin = self._frame(context, prim)
        p_W = from_frame(y.reshape(-1, 3), R, origin)
        v_W = yd.reshape(-1, 3) @ R.T
        a_W = ydd.reshape(-1, 3) @ R.T
        for j, h in enumerate(prim.hands):
            i = self._hands.index(h)
            o = self._o_hand + _HAND * i
            s[o : o + 3] = p_W[j]
            s[o + 10 : o + 13] = v_W[j]
            s[o + 16 : o + 19] = a_W[j]
            odmp = prim.orientation.get(h)
            if odmp is None:
                continue
            oq = self._o_q + 7 * i
            q, eta, _, omega = orientation_step(
                s[oq : oq + 4], s[oq + 4 : oq + 7], s[_H_X], odmp.goal_, odmp.weights_,
                odmp.centers_, odmp.widths_, odmp.gains_, prim.tau * odmp.duration_, dt,
            )  # fmt: skip
            s[oq : oq + 4] = q
            s[oq + 4 : oq + 7] = eta
            q_W = quat_multiply(X_WO[3:], q) if prim.frame == "object" else q
            s[o + 3 : o + 7] = q_W if q_W[0] >= 0 else -q_W
            omega_W = R @ omega
            s[o + 13 : o + 16] = (omega_W - s[o + 7 : o + 10]) / dt  # backward difference
            s[o + 7 : o + 10] = omega_W
        s[_H_X] = x_new
        s[_H_T] += dt
        if s[_H_T] >= T - 1e-9:
            self._stop(s)
