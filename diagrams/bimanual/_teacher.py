"""A scripted teacher for the bimanual grasp-and-lift: hand-pose plans in the box frame.

Pure numpy (plus ``RigidTransform`` for frames): the plan is a list of way-points for both palms,
expressed in the box frame at the start, joined by minimum-jerk segments and sampled at the
control rate. ``diagrams.bimanual`` plays it through the station.

The demonstrated task (the bimanual box lift of the thesis [1]_): both palms move next to the
box's side faces; the first hand (drawn at random, not by the box's side) touches its face and
pushes the box sideways on the table towards the other hand; the second hand meets the box at
its pushed position; both squeeze, lift and hold.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Section 5.5.2.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from systems.pose_vector import pose_to_vector

__all__ = [
    "PALM_RPY_DEG",
    "PHASE_NAMES",
    "SEGMENT_NAMES",
    "GraspPlan",
    "TeacherConfig",
    "min_jerk",
    "palm_rotation",
    "plan_grasp_and_lift",
]

PHASE_NAMES = ("no contact", "left hand", "right hand", "both hands", "lifted")
SEGMENT_NAMES = ("pre-approach", "first hand", "push", "second hand", "squeeze", "lift", "hold",
                 "put down", "second hand releases", "first hand releases", "rest")
# both palms' orientation (world roll, pitch, yaw; deg) for a box at zero yaw: palm down
PALM_RPY_DEG = (0.0, 180.0, 0.0)


@dc.dataclass
class TeacherConfig:
    """How the teacher shows the task.

    Attributes
    ----------
    clearance : float
        Palm distance from its box face after the pre-approach (m).
    press_depth : float
        A touching hand is commanded this far inside its face (m). The arm is compliant, so the
        depth sets the contact force; it exceeds half the spread of the box widths, so a hand
        commanded to the face of a box of average width still presses on every box.
    squeeze_depth : float
        Both hands at the end of the squeeze, inside their faces (m).
    squeeze_press_down : float
        The hands are this much lower while squeezing (m).
    lift_height : float
        Commanded lift (m); the box rises a little less (compliance, slip).
    hold_time : float
        Holding the lifted box (s).
    release_durations : tuple of 4 float
        After the hold (s): putting the box down, the second hand letting go (back to its
        clearance), the first hand letting go, resting. Empty: the demonstration ends holding
        the box up. The releases show contacts being broken, so that a model learns what moving
        a touching hand away from the box does.
    grip : float
        Finger opening while grasping (m; closed: the inner finger presses).
    durations : tuple of 6 float
        Segment durations (s): pre-approach, first hand, push, second hand, squeeze, lift.
    timing_jitter : float
        Relative, uniform jitter of each duration.
    noise : float
        Per-hand way-point offset (m), constant over a demonstration.
    first_left_probability : float
        Probability that the left hand is the first (pushing) hand, independent of where the box
        stands.
    push_distance : tuple of 2 float
        Range (m) of the planned box displacement by the push towards the other hand (uniform);
        the second hand meets the box there.
    push_end_depth : float
        The pushing hand ends the push this far inside the face of the box at its planned
        position (m): about the arm's deflection where its force balances the table friction
        and the box stops, so the box ends near the planned displacement.
    """

    clearance: float = 0.08
    press_depth: float = 0.009
    squeeze_depth: float = 0.014
    squeeze_press_down: float = 0.003
    lift_height: float = 0.11
    hold_time: float = 1.2
    release_durations: tuple[float, ...] = ()
    grip: float = 0.0
    durations: tuple[float, ...] = (1.0, 1.1, 1.2, 1.1, 0.8, 1.6)
    timing_jitter: float = 0.15
    noise: float = 0.002
    first_left_probability: float = 0.5
    push_distance: tuple[float, float] = (0.02, 0.06)
    push_end_depth: float = 0.003


@dc.dataclass
class GraspPlan:
    """A sampled plan.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Sample times (s).
    left, right : ndarray, shape (T, 7)
        Palm poses ``[x y z qw qx qy qz]`` (world, m).
    left_velocity, right_velocity : ndarray, shape (T, 3)
        Their linear velocities (m/s).
    grip : ndarray, shape (T,)
        Finger opening (m).
    first_hand : str
        ``"left"`` or ``"right"``: the hand that touches first and pushes.
    segment_times : ndarray, shape (8,)
        Start of each segment of ``SEGMENT_NAMES`` and the end of the plan (s).
    push_distance : float
        Planned box displacement by the push (m).
    push_direction : ndarray, shape (3,)
        Unit vector of the push (world): the box's y axis towards the second hand.
    """

    t: np.ndarray
    left: np.ndarray
    right: np.ndarray
    left_velocity: np.ndarray
    right_velocity: np.ndarray
    grip: np.ndarray
    first_hand: str
    segment_times: np.ndarray
    push_distance: float
    push_direction: np.ndarray


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend ``10 s^3 - 15 s^4 + 6 s^5`` of ``s`` in [0, 1], shape of ``s``."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def palm_rotation(side: str, X_WB: RigidTransform) -> RotationMatrix:
    """Palm orientation for a side grasp of the box at ``X_WB``: ``PALM_RPY_DEG`` turned by the
    box's rotation.

    The same for both hands: palm facing down (palm-contact +z = world -z), the palm's +y along
    the box's +y, fingers hanging beside the box face. The left hand's finger with the tactile
    pin (``finger_left``) is then on the outside and its inner finger (``finger_right``, the
    vibration sensor's joint) presses on the face; the right hand, which carries no sensor,
    presses with ``finger_left``. (The right palm turned 180 deg about z instead would put the
    right arm's last joint at its limit over the grasp workspace.)

    Parameters
    ----------
    side : str
        ``"left"`` or ``"right"``.
    X_WB : RigidTransform
        Box pose (world).

    Returns
    -------
    RotationMatrix
        ``R_W_palm``, the palm-contact frame's orientation in the world.
    """
    if side not in ("left", "right"):
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return X_WB.rotation() @ RotationMatrix(RollPitchYaw(np.radians(PALM_RPY_DEG)))


def plan_grasp_and_lift(
    X_WB: RigidTransform,
    box_size: np.ndarray,
    start_left: np.ndarray,
    start_right: np.ndarray,
    rng: np.random.Generator,
    config: TeacherConfig | None = None,
    dt: float = 0.01,
    finger_offset: float = 0.014,
    finger_length: float = 0.04,
) -> GraspPlan:
    """Plan both palms' poses for one demonstration.

    Parameters
    ----------
    X_WB : RigidTransform
        Initial box pose in the world.
    box_size : ndarray, shape (3,)
        Box extents (m).
    start_left, start_right : ndarray, shape (7,)
        The palms' current poses (world).
    rng : numpy.random.Generator
        Source of the hand order, push distance, way-point noise and timing jitter.
    config : TeacherConfig, optional
    dt : float
        Sampling period (s).
    finger_offset : float
        Lateral distance from the palm-contact frame to the inner finger's contact face with
        the fingers closed (m); half the grip opening is added.
    finger_length : float
        How far the fingers reach below the palm pad (m).

    Returns
    -------
    GraspPlan
    """
    cfg = config or TeacherConfig()
    n_grasp = SEGMENT_NAMES.index("hold")
    if len(cfg.durations) != n_grasp:
        raise ValueError(f"config.durations must hold {n_grasp} numbers, got "
                         f"{len(cfg.durations)}")
    lo, hi = cfg.push_distance
    if not 0.0 <= lo <= hi:
        raise ValueError(f"config.push_distance must be (low, high) with 0 <= low <= high, got "
                         f"{cfg.push_distance}")
    other = {"left": "right", "right": "left"}
    sign = {"left": 1.0, "right": -1.0}
    first = "left" if rng.random() < cfg.first_left_probability else "right"
    second = other[first]
    push = float(rng.uniform(lo, hi))
    half_width = 0.5 * float(box_size[1])
    lateral = finger_offset + 0.5 * cfg.grip
    # the pad sits just above the box top, so the fingers cover the top of the side face
    pad_height = 0.5 * float(box_size[2]) + max(0.007, finger_length - 0.5 * float(box_size[2]))

    # A constant offset per hand: a teacher is not exact, but does not jitter either (a
    # vertical jitter while squeezing would lift the box early by friction).
    offset = {s: rng.normal(0.0, cfg.noise, 3) * np.array([1.0, 0.3, 0.5]) for s in sign}
    # the box after the push: shifted along its own y axis, away from the first hand
    shift = np.array([0.0, -sign[first] * push, 0.0])

    def palm(side: str, depth: float, dz: float = 0.0, pushed: bool = True) -> np.ndarray:
        """Palm pose vector (7,) ``depth`` inside the face of the box (pushed or not)."""
        p_B = np.array([0.0, sign[side] * (half_width + lateral - depth), pad_height + dz])
        p_B = p_B + offset[side] + (shift if pushed else 0.0)
        return pose_to_vector(RigidTransform(palm_rotation(side, X_WB), X_WB @ p_B))

    f, s = first, second
    way = {"left": [np.asarray(start_left, float)], "right": [np.asarray(start_right, float)]}
    # pre-approach: the first hand beside its face, the second beside its face after the push
    way[f].append(palm(f, -cfg.clearance, pushed=False))
    way[s].append(palm(s, -cfg.clearance))
    # the first hand touches and presses, then pushes; the second waits
    way[f] += [palm(f, cfg.press_depth, pushed=False), palm(f, cfg.push_end_depth)]
    way[s] += [way[s][-1]] * 2
    # the second hand touches the pushed box; the first holds it
    way[f].append(way[f][-1])
    way[s].append(palm(s, cfg.press_depth))
    for side in ("left", "right"):
        # squeeze with a slight downward bias: the arm's compliance under the squeezing load
        # must not drag a light box up by friction before the lift
        squeeze = palm(side, cfg.squeeze_depth, -cfg.squeeze_press_down)
        lifted = squeeze.copy()
        lifted[2] += cfg.lift_height
        way[side] += [squeeze, lifted, lifted]
    if len(cfg.release_durations):
        if len(cfg.release_durations) != 4:
            raise ValueError(f"release_durations must hold 4 durations or none, got "
                             f"{cfg.release_durations!r}")
        for side in ("left", "right"):  # put the box down where it was squeezed
            way[side].append(palm(side, cfg.squeeze_depth, -cfg.squeeze_press_down))
        # the second hand lets go first, then the first hand; then both rest
        way[s].append(palm(s, -cfg.clearance))
        way[f].append(way[f][-1])
        way[f].append(palm(f, -cfg.clearance))
        way[s].append(way[s][-1])
        for side in ("left", "right"):
            way[side].append(way[side][-1])
    durations = np.array(tuple(cfg.durations) + (cfg.hold_time,)
                         + tuple(cfg.release_durations), float)
    durations *= 1.0 + rng.uniform(-cfg.timing_jitter, cfg.timing_jitter, len(durations))
    knots = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.arange(0.0, knots[-1] + 0.5 * dt, dt)
    seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(durations) - 1)
    blend = min_jerk((t - knots[seg]) / durations[seg])[:, None]
    out = {}
    for side in ("left", "right"):
        W = np.array(way[side])
        pose = W[seg] + blend * (W[seg + 1] - W[seg])
        pose[:, 3:] /= np.linalg.norm(pose[:, 3:], axis=1, keepdims=True)
        out[side] = pose
    return GraspPlan(
        t=t,
        left=out["left"],
        right=out["right"],
        left_velocity=np.gradient(out["left"][:, :3], dt, axis=0),
        right_velocity=np.gradient(out["right"][:, :3], dt, axis=0),
        grip=np.full_like(t, cfg.grip),
        first_hand=first,
        segment_times=knots,
        push_distance=push,
        push_direction=X_WB.rotation().matrix() @ np.array([0.0, -sign[first], 0.0]),
    )
