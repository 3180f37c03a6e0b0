"""Cutting demonstrations into phase-transition segments.

A demonstration's phase sequence (the learned phase model's Viterbi path, never ground truth) is
a run of phases; each change ``i -> j`` is a phase transition. The segment of a transition
starts where phase ``i`` begins (or where the demonstration begins) and ends ``margin`` samples
after phase ``j`` begins (clipped where ``j`` ends), so that the movement learned from it
establishes the new contact rather than stopping on its threshold.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from models.phase import merge_short_runs
from models.validation import check_array

__all__ = ["Segment", "moving_hands", "phase_runs", "transition_segments"]


@dataclass(frozen=True)
class Segment:
    """One phase transition of one demonstration.

    Attributes
    ----------
    demo : int
        Index of the demonstration.
    source, target : int
        Phases before and after the transition.
    start, stop : int
        Sample range ``[start, stop)`` of the segment in the demonstration's arrays.
    hands : tuple of str
        The hands that move during the segment.
    """

    demo: int
    source: int
    target: int
    start: int
    stop: int
    hands: tuple[str, ...]


def phase_runs(phases: np.ndarray, min_length: int = 15) -> list[tuple[int, int, int]]:
    """Runs ``(phase, start, stop)`` of a phase sequence, runs shorter than ``min_length``
    samples merged into the run before them (:func:`models.phase.merge_short_runs`: a flicker
    of the path is not a transition).

    Parameters
    ----------
    phases : array_like of int, shape (T,)
    min_length : int
        Shortest run kept, >= 1.
    """
    z = merge_short_runs(check_array(phases, "phases", shape=(None,), dtype=np.int64),
                         int(min_length))
    if len(z) == 0:
        return []
    edges = np.flatnonzero(np.diff(z)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [len(z)]])
    return [(int(z[a]), int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def moving_hands(hand_positions: Mapping[str, np.ndarray], min_path: float = 0.02
                 ) -> tuple[str, ...]:
    """The hands whose path over the samples is at least ``min_path`` metres long.

    Parameters
    ----------
    hand_positions : mapping of str to ndarray, shape (T, 3)
        Positions of each hand (m).
    min_path : float
        Path length (m) above which a hand counts as moving.
    """
    out = []
    for hand, p in hand_positions.items():
        p = check_array(p, f"hand_positions[{hand!r}]", shape=(None, 3))
        if np.linalg.norm(np.diff(p, axis=0), axis=1).sum() >= min_path:
            out.append(hand)
    return tuple(out)


def transition_segments(phases: Sequence[np.ndarray],
                        hand_positions: Sequence[Mapping[str, np.ndarray]], *,
                        margin: int = 30, min_length: int = 15, min_path: float = 0.02
                        ) -> list[Segment]:
    """Every phase transition of every demonstration as a :class:`Segment`.

    Parameters
    ----------
    phases : sequence of ndarray of int, shape (T_n,)
        Each demonstration's phase per sample (aligned with its arrays).
    hand_positions : sequence of mapping of str to ndarray, shape (T_n, 3)
        Each demonstration's hand positions (m), used to tell which hands move.
    margin : int
        Samples a segment runs past the start of its target phase (clipped at its end).
    min_length : int
        Shortest phase run kept (:func:`phase_runs`).
    min_path : float
        Path length (m) of a moving hand (:func:`moving_hands`).
    """
    if len(phases) != len(hand_positions):
        raise ValueError(f"phases and hand_positions must have the same length, got "
                         f"{len(phases)} and {len(hand_positions)}")
    if int(margin) < 0:
        raise ValueError(f"margin must be >= 0 samples, got {margin!r}")
    out = []
    for n, (z, hands) in enumerate(zip(phases, hand_positions, strict=True)):
        runs = phase_runs(z, min_length)
        for (src, start, _), (dst, t_in, t_out) in zip(runs, runs[1:], strict=False):
            stop = min(t_in + int(margin), t_out)
            moved = moving_hands({h: p[start:stop] for h, p in hands.items()}, min_path)
            out.append(Segment(n, src, dst, start, stop, moved))
    return out
