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
  is fixed in its frame (:data:`models.dmp.FRAMES`): ``"object"`` (relative to ``object.pose``,
  read at every update, so the goal follows the object), ``"object_start"`` (relative to
  ``object.pose`` read once at the trigger and latched: the goal stays where it was when the
  object moves, e.g. under a push), ``"hand_start"`` (each hand's measured position at the
  trigger, latched, with world axes: a displacement) or ``"world"``. ``object.pose`` is read only
  by the object frames. Orientation is either held at the measured orientation at the start, or
  played by one orientation DMP per hand, relative to the object orientation (current or
  latched) for the object frames and to the hand's latched start orientation for
  ``"hand_start"``.
- A running primitive is integrated with :func:`models.dmp.dmp_step`; hands the primitive does
  not move hold their desired pose. ``primitive.done`` is 0 while a primitive runs and 1 otherwise
  (before the first trigger, after a primitive's movement time ``tau * duration`` and after a
  stop); after the end every hand holds its last desired pose with zero velocity. For a fixed
  object pose the commanded positions and velocities are :meth:`models.dmp.Primitive.rollout`
  mapped to the world (:meth:`models.dmp.Primitive.frame_pose`).
- A trigger with a negative index stops the running primitive (hold). An index beyond the
  library raises ``ValueError`` during the simulation.

Outputs are computed from the state only (no direct feedthrough), so the source can close a loop
with the station's measured poses without an algebraic loop. Unconnected inputs: ``object.pose``
reads as the identity (object frame = world frame), ``primitive.index`` as -1 and
``primitive.trigger`` as 0; the ``<hand>.pose`` inputs are required.

State. One discrete state vector (:attr:`DmpTrajectorySource.state_names` names its entries), read
and written through named views: a header (:class:`pydrake.common.containers.namedview` with the
fields ``initialised, running, index, trigger, t, x``), the latched ``object_start`` pose, one
block per hand (desired position, orientation, angular and translational velocity and
acceleration, the latched start pose and the orientation DMP's ``q`` and ``eta``) and the
running primitive's position DMP state ``y, z, y0`` (3 per moved hand, in the primitive's hand
order). The layout and the views are in :mod:`systems.sequencing._dmp_source_state`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from models.dmp import (
    Demonstration,
    Primitive,
    amplitude,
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
from systems.sequencing._dmp_source_state import _Header, _State, _StateLayout

__all__ = ["DmpTrajectorySource"]

_IDENTITY_POSE = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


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
    start_from : {"measured", "desired"}
        Where a primitive starts: the hands' measured poses, or the poses the source commands
        (after the initialisation these are the measured ones). ``"desired"`` keeps the offset
        of a hand commanded into an object (a squeeze: the hand cannot reach the commanded pose,
        so starting from the measured one would release the grip) across primitives.

    Examples
    --------
    A displacement primitive played from a fixed measured pose:

    >>> import numpy as np
    >>> from pydrake.systems.analysis import Simulator
    >>> from models.dmp import Demonstration, Primitive, minimum_jerk
    >>> t = np.linspace(0.0, 0.5, 51)
    >>> p = minimum_jerk(t, [0.0, 0.0, 0.0], [0.0, 0.0, 0.1], 0.5)
    >>> demo = Demonstration(t, {"right_hand": np.column_stack([p, np.tile([1.0, 0, 0, 0],
    ...                                                                    (51, 1))])})
    >>> up = Primitive.learn("up", demo, frame="hand_start", n_basis=10)
    >>> source = DmpTrajectorySource([up], ("right_hand",))
    >>> simulator = Simulator(source)
    >>> context = simulator.get_mutable_context()
    >>> _ = source.GetInputPort("right_hand.pose").FixValue(context, [0.3, 0, 0.5, 1, 0, 0, 0])
    >>> _ = source.GetInputPort("primitive.index").FixValue(context, [0.0])
    >>> _ = source.GetInputPort("primitive.trigger").FixValue(context, [1.0])
    >>> _ = simulator.AdvanceTo(0.7)
    >>> np.round(source.GetOutputPort("right_hand.pose_desired").Eval(context)[:3], 3)
    array([0.3, 0. , 0.6])
    >>> source.GetOutputPort("primitive.done").Eval(context)
    array([1.])
    """

    def __init__(
        self,
        primitives: Sequence[Primitive],
        hand_names: Sequence[str] = ("left_hand", "right_hand"),
        control_period: float = 0.01,
        name: str = "dmp_source",
        initial_poses: Mapping[str, np.ndarray] | None = None,
        start_from: str = "measured",
    ) -> None:
        super().__init__()
        if start_from not in ("measured", "desired"):
            raise ValueError(f"start_from must be 'measured' or 'desired', got {start_from!r}")
        self._start_from = start_from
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
        # the state's index of each primitive's hands
        self._hand_index = [[self._hands.index(h) for h in p.hands] for p in self._primitives]
        self._layout = _StateLayout(self._hands)
        initial = np.zeros(self._layout.size)
        st = _State(self._layout, initial)
        st.header.index = -1
        st.header.x = 1.0
        st.object_start[:] = _IDENTITY_POSE
        unknown = set(initial_poses or {}) - set(self._hands)
        if unknown:
            raise ValueError(f"initial_poses names hands {sorted(unknown)} not in hand_names")
        for h, hand in zip(self._hands, st.hands, strict=True):
            if initial_poses and h in initial_poses:
                pose = check_array(initial_poses[h], f"initial_poses[{h!r}]", shape=(7,))
                hand.pose_desired = np.concatenate([pose[:3], pose[3:] / np.linalg.norm(pose[3:])])
            else:
                hand.orientation = [1.0, 0.0, 0.0, 0.0]  # until the initialisation reads it
            hand.start_orientation = [1.0, 0.0, 0.0, 0.0]
            hand.q = [1.0, 0.0, 0.0, 0.0]
        self._state_index = self.DeclareDiscreteState(initial)

        self._in_index = self.DeclareVectorInputPort("primitive.index", 1)
        self._in_trigger = self.DeclareVectorInputPort("primitive.trigger", 1)
        self._in_object = self.DeclareVectorInputPort("object.pose", 7)
        self._in_hands = [self.DeclareVectorInputPort(f"{h}.pose", 7) for h in self._hands]
        for i, h in enumerate(self._hands):
            for port in ("pose_desired", "velocity_desired", "acceleration_desired"):
                self._declare_slice_output(f"{h}.{port}", self._layout.hand_slice(i, port))
        x_field = _Header.get_fields().index("x")
        self._declare_slice_output("primitive.phase", slice(x_field, x_field + 1))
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

    @property
    def state_names(self) -> tuple[str, ...]:
        """Name of each entry of the discrete state vector, e.g. ``"right_hand.position[2]"``."""
        return self._layout.names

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
        start_from: str = "measured",
    ) -> DmpTrajectorySource:
        """Build a source from a library written by :meth:`save`."""
        return cls(load_primitives(path), hand_names, control_period, name, initial_poses,
                   start_from)

    def _declare_slice_output(self, port_name: str, entries: slice) -> None:
        def calc(context, output: BasicVector) -> None:
            output.SetFromVector(context.get_discrete_state(self._state_index).value()[entries])

        self.DeclareVectorOutputPort(port_name, entries.stop - entries.start, calc,
                                     {self.discrete_state_ticket(self._state_index)})  # fmt: skip

    def _calc_done(self, context, output: BasicVector) -> None:
        header = _Header(context.get_discrete_state(self._state_index).value()[self._layout.header])
        output.SetAtIndex(0, 0.0 if header.running else 1.0)

    def _object_pose(self, context) -> np.ndarray:
        if not self._in_object.HasValue(context):
            return _IDENTITY_POSE.copy()
        X = np.array(self._in_object.Eval(context), dtype=float)
        norm = np.sqrt(X[3:] @ X[3:])
        if not (np.all(np.isfinite(X)) and norm > 1e-9):
            raise ValueError(f"{self.get_name()}: object.pose is invalid (NaN/inf or a zero "
                             f"quaternion): {X}")  # fmt: skip
        X[3:] /= norm
        return X

    def _frame(self, context, st: _State, prim: Primitive, hands: list[int]) -> tuple:
        """The primitive's frame now, per moved hand.

        Returns the position frame's axes ``R`` (3, 3) and origins (k, 3), and per hand the
        orientation frame's quaternion (None: the world) and rotation matrix.
        """
        k = len(hands)
        if prim.frame == "world":
            return np.eye(3), np.zeros((k, 3)), [None] * k, [np.eye(3)] * k
        if prim.frame == "hand_start":
            q_F = [st.hands[i].start_orientation.copy() for i in hands]
            origin = np.array([st.hands[i].start_position for i in hands])
            return np.eye(3), origin, q_F, [_rotation(q) for q in q_F]
        X_WO = self._object_pose(context) if prim.frame == "object" else st.object_start.copy()
        R = _rotation(X_WO[3:])
        return R, np.tile(X_WO[:3], (k, 1)), [X_WO[3:]] * k, [R] * k

    # ------------------------------------------------------------------- update
    def _hold_measured(self, context, st: _State) -> list:
        measured = []
        for i, hand in enumerate(st.hands):
            measured.append(self._measured(context, i))
            hand.pose_desired = measured[i]
            hand.motion = 0.0
        st.header.initialised = True
        return measured

    def _initialize(self, context, discrete_state) -> None:
        """At initialisation: hold the measured poses (triggers are read by the periodic update)."""
        st = _State(self._layout, context.get_discrete_state(self._state_index).value().copy())
        if not st.header.initialised:
            self._hold_measured(context, st)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(st.vector)

    def _update(self, context, discrete_state) -> None:
        """Periodic update: react to a trigger change (start/stop), else advance the primitive.

        A primitive started at update k outputs its start pose until update k + 1, so the
        output at ``t_k + m * control_period`` is the DMP state after m steps.
        """
        st = _State(self._layout, context.get_discrete_state(self._state_index).value().copy())
        measured = [None] * len(self._hands)
        if not st.header.initialised:  # first update: hold the measured poses
            measured = self._hold_measured(context, st)
        trigger = self._in_trigger.Eval(context)[0] if self._in_trigger.HasValue(context) else 0.0
        if trigger != st.header.trigger:
            st.header.trigger = trigger
            index = int(round(self._in_index.Eval(context)[0])) if self._in_index.HasValue(
                context) else -1  # fmt: skip
            if index >= len(self._primitives):
                raise ValueError(
                    f"{self.get_name()}: primitive.index {index} is out of range; the library "
                    f"holds {len(self._primitives)} primitives {list(self.primitive_names)}"
                )
            if index < 0:
                self._stop(st)
            else:
                self._start(context, st, index, measured)
        elif st.header.running:
            self._advance(context, st)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(st.vector)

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

    @staticmethod
    def _stop(st: _State) -> None:
        st.header.running = False
        for hand in st.hands:
            hand.motion = 0.0

    def _start(self, context, st: _State, index: int, measured: list) -> None:
        prim = self._primitives[index]
        hands = self._hand_index[index]
        running = bool(st.header.running)
        if prim.frame == "object_start":  # latch the object pose
            st.object_start[:] = self._object_pose(context)
        for i in hands:
            hand = st.hands[i]
            if self._start_from == "desired":
                pose = np.concatenate([hand.position, hand.orientation])
            else:
                pose = measured[i] if measured[i] is not None else self._measured(context, i)
            hand.start_position = pose[:3]
            hand.start_orientation = pose[3:]
        R, origin, q_F, R_q = self._frame(context, st, prim, hands)
        T = prim.duration
        n = prim.dmp.n_dims
        dmp = st.dmp
        for j, (h, i) in enumerate(zip(prim.hands, hands, strict=True)):
            hand = st.hands[i]
            dims = slice(3 * j, 3 * j + 3)
            v_W = hand.velocity if running else np.zeros(3)
            dmp.y[dims] = to_frame(hand.start_position, R, origin[j])
            dmp.z[dims] = T * (v_W @ R)
            q_start = hand.start_orientation.copy()
            hand.q = q_start if q_F[j] is None else quat_multiply(quat_conjugate(q_F[j]), q_start)
            w_W = hand.angular_velocity if running else np.zeros(3)
            hand.eta = T * (w_W @ R_q[j]) if h in prim.orientation else 0.0
            hand.position = hand.start_position  # output the start pose until the next update
            hand.orientation = q_start
            if h not in prim.orientation:  # hold the measured orientation (world frame)
                hand.angular_velocity = 0.0
                hand.angular_acceleration = 0.0
        dmp.y0[:n] = dmp.y[:n]
        st.header.running = True
        st.header.index = index
        st.header.t = 0.0
        st.header.x = 1.0

    def _advance(self, context, st: _State) -> None:
        index = int(st.header.index)
        prim = self._primitives[index]
        hands = self._hand_index[index]
        dmp = prim.dmp
        n = dmp.n_dims
        T = prim.duration
        dt = self._period
        x = st.header.x
        y0 = st.dmp.y0[:n]
        # the checked DMP.amplitude's core: y0 and the goal are this system's own finite state
        amp = amplitude(y0, dmp.goal_, dmp.amplitude_ref_, dmp.fixed_amplitude_,
                        dmp.amplitude_rule, dmp.eta)
        y, z, x_new, yd, ydd = dmp_step(
            st.dmp.y[:n], st.dmp.z[:n], x, dmp.goal_, amp, dmp.weights_, dmp.centers_,
            dmp.widths_, dmp.gains_, T, dt, y0, dmp.attractor,
        )  # fmt: skip
        st.dmp.y[:n] = y
        st.dmp.z[:n] = z
        R, origin, q_F, R_q = self._frame(context, st, prim, hands)
        p_W = from_frame(y.reshape(-1, 3), R, origin)
        v_W = yd.reshape(-1, 3) @ R.T
        a_W = ydd.reshape(-1, 3) @ R.T
        for j, (h, i) in enumerate(zip(prim.hands, hands, strict=True)):
            hand = st.hands[i]
            hand.position = p_W[j]
            hand.velocity = v_W[j]
            hand.acceleration = a_W[j]
            odmp = prim.orientation.get(h)
            if odmp is None:
                continue
            q, eta, _, omega = orientation_step(
                hand.q.copy(), hand.eta.copy(), x, odmp.goal_, odmp.weights_, odmp.centers_,
                odmp.widths_, odmp.gains_, prim.tau * odmp.duration_, dt,
            )  # fmt: skip
            hand.q = q
            hand.eta = eta
            q_W = q if q_F[j] is None else quat_multiply(q_F[j], q)
            hand.orientation = q_W if q_W[0] >= 0 else -q_W
            omega_W = R_q[j] @ omega
            hand.angular_acceleration = (omega_W - hand.angular_velocity) / dt  # backward diff.
            hand.angular_velocity = omega_W
        st.header.x = x_new
        st.header.t += dt
        if st.header.t >= T - 1e-9:
            self._stop(st)
