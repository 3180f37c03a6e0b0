"""Pose <-> 7-vector conversions used on every pose port: ``[x, y, z, qw, qx, qy, qz]``."""

from __future__ import annotations

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RigidTransform, RotationMatrix

__all__ = ["POSE_SIZE", "pose_to_vector", "vector_to_pose"]

POSE_SIZE = 7


def pose_to_vector(X: RigidTransform) -> np.ndarray:
    """Return ``[x, y, z, qw, qx, qy, qz]`` (metres, unit quaternion with qw >= 0), shape (7,).

    Examples
    --------
    >>> from pydrake.math import RigidTransform, RotationMatrix
    >>> from systems.pose_vector import pose_to_vector
    >>> pose_to_vector(RigidTransform(RotationMatrix.MakeZRotation(np.pi), [1.0, 2.0, 3.0]))
    array([1., 2., 3., 0., 0., 0., 1.])
    """
    q = X.rotation().ToQuaternion().wxyz()
    if q[0] < 0:
        q = -q
    return np.concatenate([X.translation(), q])


def vector_to_pose(v: np.ndarray) -> RigidTransform:
    """Inverse of :func:`pose_to_vector`; the quaternion is normalised (a zero one is an error).

    Parameters
    ----------
    v : array_like, shape (7,)
        ``[x, y, z, qw, qx, qy, qz]`` (metres; any non-zero quaternion).

    Returns
    -------
    RigidTransform

    Examples
    --------
    >>> from systems.pose_vector import vector_to_pose
    >>> X = vector_to_pose([1.0, 2.0, 3.0, 2.0, 0.0, 0.0, 0.0])  # normalised to the identity
    >>> X.translation(), X.rotation().IsExactlyIdentity()
    (array([1., 2., 3.]), True)
    """
    v = np.asarray(v, dtype=float)
    if v.shape != (POSE_SIZE,):
        raise ValueError(f"pose vector must have shape (7,), got {v.shape}")
    q = v[3:]
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or norm < 1e-12:
        raise ValueError(f"pose vector has an invalid quaternion {q}")
    return RigidTransform(RotationMatrix(Quaternion(q / norm)), v[:3])
