"""A scripted teacher for the bimanual grasp-and-lift: hand-pose plans in the box frame.

Pure numpy (plus ``RigidTransform`` for frames): the plan is a list of way-points for both palms,
expressed in the box frame at the start, joined by minimum-jerk segments and sampled at the
control rate. ``diagrams.bimanual`` plays it through the station.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from systems.pose_vector import pose_to_vector

__all__ = [
    "PHASE_NAMES",
    "GraspPlan",
    "TeacherConfig",
    "min_jerk",
    "palm_rotation",
    "plan_grasp_and_lift",
]

PHASE_NAMES = ("no contact", "left hand", "right hand", "both hands", "lifted")


@dc.dataclass
class TeacherConfig:
    """How the teacher shows the task. Lengths in metres, times in seconds."""

    clearance: float = 0.08  # palm distance from the box face before the approach
    press_depth: float = 0.004  # a hand touching: commanded this far inside the face
    squeeze_depth: float = 0.014  # both hands at the end of the squeeze
    squeeze_press_down: float = 0.003  # hands this much lower while squeezing
    lift_height: float = 0.11  # commanded; the box rises a little less (compliance, slip)
    hold_time: float = 1.2
    grip: float = 0.0  # finger opening while grasping (closed: the inner finger presses)
    # segment durations: pre-approach, first hand, second hand, squeeze, lift
    durations: tuple[float, ...] = (1.0, 1.1, 1.1, 0.8, 1.6)
    timing_jitter: float = 0.15  # relative, uniform
    noise: float = 0.002  # per-hand way-point offset (m), constant over a demonstration
    rule_probability: float = 0.85  # approach first with the hand on the box's side


@dc.dataclass
class GraspPlan:
    """A sampled plan: ``t`` (T,), palm poses ``left`` / ``right`` (T, 7), their linear
    velocities ``left_velocity`` / ``right_velocity`` (T, 3) and the grip (T,)."""

    t: np.ndarray
    left: np.ndarray
    right: np.ndarray
    left_velocity: np.ndarray
    right_velocity: np.ndarray
    grip: np.ndarray
    first_hand: str
    segment_times: np.ndarray


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk blend 10 s^3 - 15 s^4 + 6 s^5 of ``s`` in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def palm_rotation(side: str, X_WB: RigidTransform) -> RotationMatrix:
    """Palm orientation for a side grasp: palm facing down (palm-contact +z = -z), fingers
    hanging beside the box face, the finger with the tactile pin (the hand's ``finger_left``)
    on the outside, so the inner finger (``finger_right``) presses on the face."""
    rpy = [0.0, 180.0, 0.0] if side == "left" else [180.0, 0.0, 0.0]
    return X_WB.rotation() @ RotationMatrix(RollPitchYaw(np.radians(rpy)))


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
    box_size : (3,) array
        Box extents (m).
    start_left, start_right : (7,) arrays
        The palms' current poses (world).
    rng : numpy.random.Generator
        Source of the timing jitter, way-point noise and hand order.
    config : TeacherConfig, optional
    dt : float
        Sampling period (s).
    finger_offset : float
        Lateral distance from the palm-contact frame to the inner finger's contact face with
        the fingers closed (m); half the grip opening is added.
    finger_length : float
        How far the fingers reach below the palm pad (m).
    """
    cfg = config or TeacherConfig()
    half_width = 0.5 * float(box_size[1])
    y_box = X_WB.translation()[1]
    rule_first = "left" if y_box > 0 else "right"
    other = {"left": "right", "right": "left"}
    first = rule_first if rng.random() < cfg.rule_probability else other[rule_first]

    lateral = finger_offset + 0.5 * cfg.grip
    # the pad sits just above the box top, so the fingers cover the top of the side face
    pad_height = 0.5 * float(box_size[2]) + max(0.007, finger_length - 0.5 * float(box_size[2]))

    # A constant offset per hand: a teacher is not exact, but does not jitter either (a
    # vertical jitter while squeezing would lift the box early by friction).
    offset = {
        side: rng.normal(0.0, cfg.noise, 3) * np.array([1.0, 0.3, 0.5])
        for side in ("left", "right")
    }

    def palm_in_box(side: str, depth: float, dz: float) -> np.ndarray:
        sign = 1.0 if side == "left" else -1.0
        p_B = np.array([0.0, sign * (half_width + lateral - depth), pad_height + dz]) + offset[side]
        X = RigidTransform(palm_rotation(side, X_WB), X_WB @ p_B)
        return pose_to_vector(X)

    lift = cfg.lift_height
    way = {s: [] for s in ("left", "right")}
    for side, start in (("left", start_left), ("right", start_right)):
        way[side].append(np.asarray(start, float))
        way[side].append(palm_in_box(side, -cfg.clearance, 0.0))
    sq = cfg.squeeze_depth
    # segment 1: the first hand touches and presses; segment 2: the second hand; 3 squeeze; 4 lift
    f, s = first, other[first]
    way[f] += [palm_in_box(f, cfg.press_depth, 0.0)] * 2
    way[s] += [way[s][-1], palm_in_box(s, cfg.press_depth, 0.0)]
    for side in ("left", "right"):
        # squeeze with a slight downward bias: the arm's compliance under the squeezing load
        # must not drag a light box up by friction before the lift
        squeeze = palm_in_box(side, sq, -cfg.squeeze_press_down)
        lifted = squeeze.copy()
        lifted[2] += lift
        way[side] += [squeeze, lifted, lifted]
    durations = np.array(cfg.durations + (cfg.hold_time,))
    durations *= 1.0 + rng.uniform(-cfg.timing_jitter, cfg.timing_jitter, len(durations))
    knots = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.arange(0.0, knots[-1] + 0.5 * dt, dt)
    out = {}
    for side in ("left", "right"):
        W = np.array(way[side])
        seg = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(durations) - 1)
        s_lin = (t - knots[seg]) / durations[seg]
        blend = min_jerk(s_lin)[:, None]
        pose = W[seg] + blend * (W[seg + 1] - W[seg])
        pose[:, 3:] /= np.linalg.norm(pose[:, 3:], axis=1, keepdims=True)
        out[side] = pose
    grip = np.full_like(t, cfg.grip)
    return GraspPlan(
        t=t,
        left=out["left"],
        right=out["right"],
        left_velocity=np.gradient(out["left"][:, :3], dt, axis=0),
        right_velocity=np.gradient(out["right"][:, :3], dt, axis=0),
        grip=grip,
        first_hand=first,
        segment_times=knots,
    )
