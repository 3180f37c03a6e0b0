"""A primitive library learned from demonstrations cut at the phase model's transitions.

One DMP per observed phase transition and moving-hand set, fitted to all its segments
(:func:`models.sequencing.transition_segments`): approach and squeeze movements in the object
frame latched at the primitive's start (``"object_start"``: a push of the object is expressible,
and the goal is where the object was), movements into a phase without object support (a lift)
in the hands' start frame (``"hand_start"``: a displacement from wherever the hands are).

The DMPs use the fixed-goal attractor with the demonstrated forcing amplitude
(``attractor="goal"``, ``amplitude_rule="kroemer"``, ``eta=0``): the hands start wherever the
previous primitive or the robot's posture left them, while what the demonstrations share is
the approach near the goal (a pause at a clearance from the box face, then a slow approach). A
fixed forcing term reproduces such a via point at its demonstrated offset from the goal after
the spring's response to the start has decayed, whatever the start; a forcing term scaled by
the start-goal distance, or added to a minimum-jerk line from the start, moves it with the
start (and with it the approach speed at contact). Two
task primitives that the demonstrations never show separately are added as given
displacements of both hands [1]_: 10 cm to the left and 10 cm up.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, section 5.5.2.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from models.dmp import Demonstration, Primitive, minimum_jerk
from models.sequencing._segments import Segment
from models.validation import check_array, check_positive

__all__ = [
    "LibraryEntry",
    "TASK_PRIMITIVES",
    "TRANSITION_DMP_OPTIONS",
    "learn_transition_primitives",
    "task_primitive",
]

#: DMP hyper-parameters of the transition primitives (module docstring)
TRANSITION_DMP_OPTIONS = {"attractor": "goal", "amplitude_rule": "kroemer", "eta": 0.0}

#: the task primitives (name -> displacement of both hands, world frame, m)
TASK_PRIMITIVES = {"task_left": (0.0, 0.10, 0.0), "task_up": (0.0, 0.0, 0.10)}


@dataclass(frozen=True)
class LibraryEntry:
    """Where a primitive of the library applies.

    Attributes
    ----------
    name : str
    source, target : int or None
        The phase transition it was learned for; None for a task primitive (executable from
        any phase, it ends the trial).
    n_segments : int
        Demonstration segments it was fitted to (0 for a task primitive).
    """

    name: str
    source: int | None
    target: int | None
    n_segments: int

    @property
    def is_task(self) -> bool:
        """Whether this is a task primitive."""
        return self.source is None


def _segment_demonstration(arrays: Mapping[str, np.ndarray], seg: Segment,
                           hand_keys: Mapping[str, str]) -> Demonstration:
    t = np.asarray(arrays["t"][seg.start:seg.stop], float)
    poses = {h: np.asarray(arrays[hand_keys[h]][seg.start:seg.stop], float) for h in seg.hands}
    return Demonstration(t - t[0], poses, np.asarray(arrays["box_pose"][seg.start], float))


def learn_transition_primitives(
    demonstrations: Sequence[Mapping[str, np.ndarray]],
    segments: Sequence[Segment],
    phase_names: Sequence[str],
    lift_targets: Sequence[int] = (),
    *,
    hand_keys: Mapping[str, str] | None = None,
    min_segments: int = 3,
    n_basis: int = 30,
    dmp_options: Mapping[str, object] | None = None,
) -> tuple[list[Primitive], list[LibraryEntry]]:
    """One primitive per (transition, moving-hand set) seen in at least ``min_segments`` segments.

    Parameters
    ----------
    demonstrations : sequence of mapping
        Each demonstration's arrays: ``t`` (T,) s, ``box_pose`` (T, 7) and each hand's palm
        poses (T, 7) under ``hand_keys``.
    segments : sequence of Segment
        From :func:`models.sequencing.transition_segments` on the same demonstrations.
    phase_names : sequence of str
        Name of each phase (:func:`models.sequencing.phase_names`), used in primitive names.
    lift_targets : sequence of int
        Target phases whose primitives are displacements of the hands (``"hand_start"``);
        every other primitive is in the latched object frame (``"object_start"``).
    hand_keys : mapping of str to str, optional
        Hand name -> array key, default ``{"left_hand": "left_pose", "right_hand": "right_pose"}``.
    min_segments : int
        Fewest segments a primitive is learned from (rarer transitions are dropped).
    n_basis : int
        DMP basis functions.
    dmp_options : mapping, optional
        DMP hyper-parameters (default :data:`TRANSITION_DMP_OPTIONS`).

    Returns
    -------
    primitives : list of Primitive
    entries : list of LibraryEntry
        Same order as ``primitives``.
    """
    keys = dict(hand_keys or {"left_hand": "left_pose", "right_hand": "right_pose"})
    if int(min_segments) < 1:
        raise ValueError(f"min_segments must be >= 1, got {min_segments!r}")
    groups: dict[tuple[int, int, tuple[str, ...]], list[Segment]] = {}
    for seg in segments:
        if not 0 <= seg.demo < len(demonstrations):
            raise ValueError(f"segment of demonstration {seg.demo}: there are only "
                             f"{len(demonstrations)} demonstrations")
        if seg.hands and seg.stop - seg.start >= 3:
            groups.setdefault((seg.source, seg.target, tuple(sorted(seg.hands))), []).append(seg)
    by_transition: dict[tuple[int, int], int] = {}
    for src, dst, _ in groups:
        by_transition[(src, dst)] = by_transition.get((src, dst), 0) + 1
    primitives, entries = [], []
    for (src, dst, hands), segs in sorted(groups.items()):
        if len(segs) < int(min_segments):
            continue
        name = f"{phase_names[src]}_to_{phase_names[dst]}"
        if by_transition[(src, dst)] > 1:
            name += "_" + "_".join(h.split("_")[0] for h in hands)
        demos = [_segment_demonstration(demonstrations[s.demo], s, keys) for s in segs]
        frame = "hand_start" if dst in set(lift_targets) else "object_start"
        primitives.append(Primitive.learn(name, demos, frame=frame, n_basis=n_basis,
                                          **dict(dmp_options or TRANSITION_DMP_OPTIONS)))
        entries.append(LibraryEntry(name, int(src), int(dst), len(segs)))
    return primitives, entries


def task_primitive(name: str, displacement: Sequence[float], duration: float = 1.5,
                   hands: Sequence[str] = ("left_hand", "right_hand"), dt: float = 0.01,
                   n_basis: int = 30) -> Primitive:
    """A primitive that moves ``hands`` together by ``displacement`` (m, world axes).

    A minimum-jerk movement of ``duration`` seconds from each hand's start position
    (``"hand_start"`` frame), orientation held.
    """
    d = check_array(displacement, "displacement", shape=(3,))
    check_positive(duration, "duration")
    t = np.arange(0.0, float(duration) + 0.5 * dt, dt)
    pos = minimum_jerk(t, np.zeros(3), d, float(t[-1]))
    pose = np.hstack([pos, np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))])
    return Primitive.learn(name, Demonstration(t, {h: pose for h in hands}), frame="hand_start",
                           n_basis=n_basis)
