"""Orientation DMP (unit quaternions) and the task-frame / quaternion helpers."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.dmp import (
    DMP,
    OrientationDMP,
    approach_frame,
    from_frame,
    minimum_jerk,
    pose_compose,
    pose_inverse,
    quat_conjugate,
    quat_exp,
    quat_from_matrix,
    quat_log,
    quat_multiply,
    quat_to_matrix,
    to_frame,
)


def _angle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return 2.0 * np.linalg.norm(quat_log(quat_multiply(p, quat_conjugate(q))), axis=-1)


def _rotation_demo() -> tuple[np.ndarray, np.ndarray, float]:
    t = np.linspace(0.0, 1.2, 601)
    axis = np.array([0.3, 0.5, -0.8]) / np.linalg.norm([0.3, 0.5, -0.8])
    angle = minimum_jerk(t, [0.0], [1.2], 1.2)[:, 0]
    q0 = np.array([0.9, 0.1, 0.3, 0.2]) / np.linalg.norm([0.9, 0.1, 0.3, 0.2])
    return t, quat_multiply(quat_exp(0.5 * angle[:, None] * axis), q0), 1.2


def test_quaternion_helpers_round_trip(rng: np.random.Generator) -> None:
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    for qi in q:
        qi = qi if qi[0] >= 0 else -qi
        assert_allclose(quat_from_matrix(quat_to_matrix(qi)), qi, atol=1e-12)
    assert_allclose(quat_exp(quat_log(q)) * np.sign(q[:, :1]), q, atol=1e-12)
    assert_allclose(quat_multiply(q, quat_conjugate(q)), np.tile([1.0, 0, 0, 0], (20, 1)),
                    atol=1e-12)  # fmt: skip
    R = quat_to_matrix(q)
    assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    pose = np.concatenate([rng.normal(size=3), q[0]])
    ident = pose_compose(pose, pose_inverse(pose))
    assert_allclose(ident[:3], 0.0, atol=1e-12)
    assert_allclose(np.abs(ident[3]), 1.0, atol=1e-12)


def test_orientation_dmp_reproduces_and_reaches_a_new_goal() -> None:
    t, Q, T = _rotation_demo()
    odmp = OrientationDMP(n_basis=30).fit(t, Q)
    tr, Qr, Om = odmp.rollout(dt=0.01)
    assert_allclose(np.linalg.norm(Qr, axis=1), 1.0, atol=1e-12)
    ref = Q[np.round(tr / (t[1] - t[0])).astype(int)]
    err = _angle_between(Qr, ref)
    assert np.sqrt(np.mean(err**2)) <= 0.01 * 1.2
    goal = quat_multiply(quat_exp(np.array([0.0, 0.0, 0.35])), Q[-1])
    _, Qg, Omg = odmp.rollout(duration=2 * T, dt=0.01, goal=goal)
    assert _angle_between(Qg[-1], goal) < 1e-3 * 1.2
    assert np.linalg.norm(Omg[-1]) < 1e-2
    with pytest.raises(ValueError, match=r"goal must have shape \(4\)"):
        odmp.rollout(goal=[1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="goal must be a non-zero quaternion"):
        odmp.rollout(goal=np.zeros(4))
    with pytest.raises(ValueError, match="q0 must be a non-zero quaternion"):
        odmp.rollout(q0=np.zeros(4))
    with pytest.raises(ValueError, match="duration"):
        odmp.rollout(duration=-1.0)


def test_orientation_dmp_bad_input_and_persistence(tmp_path) -> None:
    t, Q, _ = _rotation_demo()
    bad = Q.copy()
    bad[5] = np.nan
    with pytest.raises(ValueError, match="Q contains NaN"):
        OrientationDMP().fit(t, bad)
    with pytest.raises(ValueError, match="strictly increasing"):
        OrientationDMP().fit(t[::-1], Q)
    odmp = OrientationDMP(n_basis=15).fit(t, Q)
    loaded = OrientationDMP.load(odmp.save(tmp_path / "rot"))
    assert_allclose(loaded.rollout(dt=0.02)[1], odmp.rollout(dt=0.02)[1])


def test_approach_frame_axes_follow_figure_2_4() -> None:
    s = np.array([0.2, 0.5, 0.3])
    g = np.array([0.6, 0.1, 0.4])
    a = np.array([1.0, 0.0, -1.0])
    R = approach_frame(s, g, a)
    assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert_allclose(np.linalg.det(R), 1.0)
    assert_allclose(R[:, 0], a / np.linalg.norm(a))
    assert (g - s) @ R[:, 1] > 0  # Y points from s towards g
    assert abs((g - s) @ R[:, 2]) < 1e-12  # the goal lies in the X-Y plane
    pts = np.array([s, g])
    assert_allclose(from_frame(to_frame(pts, R, s), R, s), pts)
    # parallel start-goal and approach: still a valid frame
    R2 = approach_frame(s, s + 2 * a, a)
    assert_allclose(R2.T @ R2, np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match="non-zero direction"):
        approach_frame(s, g, np.zeros(3))


def test_reach_in_the_approach_frame_keeps_its_approach_direction() -> None:
    """Figure 2.4: learn a reach that ends moving along +X_a, replay it for new goals."""
    t = np.linspace(0, 1, 401)
    # demonstration in the approach frame: lateral move done early, final approach along X
    x = minimum_jerk(t, [-0.2], [0.0], 1.0)[:, 0]
    y = minimum_jerk(np.minimum(t * 1.6, 1.0), [0.0], [0.15], 1.0)[:, 0]
    dmp = DMP(3, n_basis=30).fit(t, np.column_stack([x, y - 0.15, np.zeros_like(t)]))
    for goal, approach, start in [
        (np.array([0.5, 0.2, 0.1]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 0.4])),
        (np.array([0.3, -0.4, 0.2]), np.array([1.0, 1.0, -0.5]), np.array([0.0, -0.8, 0.5])),
    ]:
        R = approach_frame(start, goal, approach)
        y0 = to_frame(start, R, goal)
        _, Yf, Ydf, _ = dmp.rollout(dt=0.005, y0=y0, goal=np.zeros(3))
        W = from_frame(Yf, R, goal)
        Wd = Ydf @ R.T
        assert_allclose(W[0], start, atol=1e-12)
        assert_allclose(W[-1], goal, atol=2e-3)
        # in the last 20% of the reach the hand moves (within 10 degrees) along the approach
        late = Wd[int(0.8 * len(Wd)) : -5]
        cos = late @ (approach / np.linalg.norm(approach)) / np.linalg.norm(late, axis=1)
        assert np.all(cos > np.cos(np.deg2rad(10)))
