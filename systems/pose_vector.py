"""Pose <-> 7-vector conversions used on every pose port: ``[x, y, z, qw, qx, qy, qz]``."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

__all__ = ["POSE_SIZE", "pose_to_vector", "vector_to_pose"]

POSE_SIZE = 7


def pose_to_vector(X: RigidTransform) -> np.ndarray:
    """Return ``[x, y, z, qw, qx, qy, qz]`` (metres, unit quaternion with qw >= 0)."""
    q = X.rotation().ToQuaternion().wxyz()
    if q[0] < 0:
        q = -q
    return np.concatenate([X.translation(), q])


def vector_to_pose(v: np.ndarray) -> RigidTransform:
    """Inverse of :func:`pose_to_vector`; the quaternion is normalised (a zero one is an error)."""
    v = np.asarray(v, dtype=float)
    if v.shape != (POSE_SIZE,):
        raise ValueError(f"pose vector must have shape (7,), got {v.shape}")
    q = v[3:]
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"pose vector has an invalid quaternion {q}")
    return RigidTransform(RotationMatrix(Quaternion(q / norm)), v[:3])
