"""Task frames for primitives and the unit-quaternion / pose-vector algebra they need (numpy only).

Poses are 7-vectors ``[x, y, z, qw, qx, qy, qz]`` (docs/ports.md); quaternions are ``(..., 4)``
arrays in ``w, x, y, z`` order. Two kinds of task frame are used by the DMP source:

- the *object frame*: positions relative to the object pose, so a primitive learned next to one
  box pose replays next to any other box pose, approaching from the same side of the box;
- the *approach frame* of the thesis [1]_ (figure 2.4): origin at the start ``s``, ``X`` along
  the desired approach direction ``a``, ``Y`` perpendicular to ``X`` and pointing from ``s``
  towards the goal ``g``, ``Z = X x Y``. A reach expressed in it keeps its approach direction
  for every start and goal (:func:`approach_frame`).

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015, chapter 2 (figure 2.4).
"""

from __future__ import annotations

import numpy as np

from models.validation import check_array, check_magnitude

__all__ = [
    "approach_frame",
    "from_frame",
    "pose_compose",
    "pose_inverse",
    "quat_conjugate",
    "quat_exp",
    "quat_from_matrix",
    "quat_log",
    "quat_multiply",
    "quat_to_matrix",
    "to_frame",
]


def _last_axis(x: object, name: str, size: int) -> np.ndarray:
    """A finite float array of shape (..., size), not huge (ValueError naming ``name``)."""
    arr = check_array(x, name)
    if arr.ndim == 0 or arr.shape[-1] != size:
        raise ValueError(f"{name} must have shape (..., {size}), got {arr.shape}")
    return check_magnitude(arr, name, limit=1e100)


def _nonzero_quat(q: np.ndarray, name: str) -> np.ndarray:
    if q.size and np.min(np.linalg.norm(q, axis=-1)) < 1e-12:
        raise ValueError(f"{name} must hold non-zero quaternions (w, x, y, z)")
    return q


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p q`` of quaternions.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Quaternions (w, x, y, z); the leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 4)
        The product (the rotation ``q`` followed by ``p`` for unit quaternions).

    Raises
    ------
    ValueError
        Naming the argument: not a finite (..., 4) array, or leading axes that do not broadcast.
    """
    p, q = _last_axis(p, "p", 4), _last_axis(q, "q", 4)
    try:
        np.broadcast_shapes(p.shape, q.shape)
    except ValueError as exc:
        raise ValueError(f"p and q must broadcast, got shapes {p.shape} and {q.shape}") from exc
    return _qmul(p, q)


def _qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Unchecked :func:`quat_multiply`."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, dtype=float), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate of quaternions (the inverse of a unit quaternion).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions (w, x, y, z).

    Returns
    -------
    ndarray, shape (..., 4)
        ``(w, -x, -y, -z)``.

    Raises
    ------
    ValueError
        If ``q`` is not a finite (..., 4) array.
    """
    return _qconj(_last_axis(q, "q", 4))


def _qconj(q: np.ndarray) -> np.ndarray:
    """Unchecked :func:`quat_conjugate`."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_log(q: np.ndarray) -> np.ndarray:
    """Logarithm of unit quaternions: half the rotation vector.

    Uses the shorter rotation (``q`` and ``-q`` give the same result).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Unit quaternions (w, x, y, z).

    Returns
    -------
    ndarray, shape (..., 3)
        Half the rotation vector (axis times half the angle, rad).

    Raises
    ------
    ValueError
        If ``q`` is not a finite (..., 4) array.
    """
    return _qlog(_last_axis(q, "q", 4))


def _qlog(q: np.ndarray) -> np.ndarray:
    """Unchecked :func:`quat_log`."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0.0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.maximum(s, 1e-300), 1.0)
    return v * scale


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Exponential of pure quaternions (the inverse of :func:`quat_log`).

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Half rotation vectors (rad).

    Returns
    -------
    ndarray, shape (..., 4)
        Unit quaternions (w, x, y, z).

    Raises
    ------
    ValueError
        If ``v`` is not a finite (..., 3) array.
    """
    return _qexp(_last_axis(v, "v", 3))


def _qexp(v: np.ndarray) -> np.ndarray:
    """Unchecked :func:`quat_exp`."""
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    sinc = np.where(n > 1e-12, np.sin(n) / np.maximum(n, 1e-300), 1.0)
    return np.concatenate([np.cos(n), v * sinc], axis=-1)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Quaternions (w, x, y, z), normalised here (must be non-zero).

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rotation matrices.

    Raises
    ------
    ValueError
        If ``q`` is not a finite (..., 4) array of non-zero quaternions.
    """
    return quat_to_matrix_unchecked(_nonzero_quat(_last_axis(q, "q", 4), "q"))


def quat_to_matrix_unchecked(q: np.ndarray) -> np.ndarray:
    """:func:`quat_to_matrix` without its input checks, for a finite non-zero float ``q``
    (..., 4) a caller already holds (e.g. a pose on a simulator's port): (..., 3, 3)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion of a rotation matrix (Shepperd's method).

    Parameters
    ----------
    R : array_like, shape (3, 3)
        Rotation matrix.

    Returns
    -------
    ndarray, shape (4,)
        Unit quaternion (w, x, y, z) with ``w >= 0``.

    Raises
    ------
    ValueError
        If ``R`` is not a finite (3, 3) array.
    """
    R = check_magnitude(check_array(R, "R", shape=(3, 3)), "R", limit=1e100)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q, dtype=float)
    return -q if q[0] < 0 else q


def pose_inverse(pose: np.ndarray) -> np.ndarray:
    """Inverse of poses.

    Parameters
    ----------
    pose : array_like, shape (..., 7)
        Poses ``[x, y, z, qw, qx, qy, qz]`` (unit quaternions).

    Returns
    -------
    ndarray, shape (..., 7)
        ``X_BA`` for ``X_AB``.

    Raises
    ------
    ValueError
        If ``pose`` is not a finite (..., 7) array with non-zero quaternions.
    """
    pose = _last_axis(pose, "pose", 7)
    _nonzero_quat(pose[..., 3:], "pose")
    q_inv = quat_conjugate(pose[..., 3:])
    p_inv = -np.einsum("...ij,...j->...i", quat_to_matrix(q_inv), pose[..., :3])
    return np.concatenate([p_inv, q_inv], axis=-1)


def pose_compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Composition ``a * b`` of poses (frames: ``X_AC = X_AB * X_BC``).

    Parameters
    ----------
    a, b : array_like, shape (..., 7)
        Poses ``[x, y, z, qw, qx, qy, qz]``; the leading axes broadcast.

    Returns
    -------
    ndarray, shape (..., 7)
        The composed pose (quaternion renormalised).

    Raises
    ------
    ValueError
        Naming the argument: not a finite (..., 7) array with non-zero quaternions, or leading
        axes that do not broadcast.
    """
    a, b = _last_axis(a, "a", 7), _last_axis(b, "b", 7)
    _nonzero_quat(a[..., 3:], "a")
    _nonzero_quat(b[..., 3:], "b")
    try:
        np.broadcast_shapes(a.shape, b.shape)
    except ValueError as exc:
        raise ValueError(f"a and b must broadcast, got shapes {a.shape} and {b.shape}") from exc
    p = a[..., :3] + np.einsum("...ij,...j->...i", quat_to_matrix(a[..., 3:]), b[..., :3])
    q = quat_multiply(a[..., 3:], b[..., 3:])
    return np.concatenate([p, q / np.linalg.norm(q, axis=-1, keepdims=True)], axis=-1)


def to_frame(points: np.ndarray, R: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Express world points in a frame with axes ``R`` (columns) at ``origin``.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        World points.
    R : ndarray, shape (3, 3)
        Frame axes as columns, world coordinates.
    origin : ndarray, shape (3,)
        Frame origin, world coordinates.

    Returns
    -------
    ndarray, shape (..., 3)
        Frame coordinates ``(p - origin) R``.

    Raises
    ------
    ValueError
        Naming the argument: not finite, or not of the shapes above.
    """
    points, R, origin = _frame_args(points, R, origin)
    return (points - origin) @ R


def _frame_args(points: object, R: object, origin: object) -> tuple[np.ndarray, ...]:
    return (_last_axis(points, "points", 3),
            check_magnitude(check_array(R, "R", shape=(3, 3)), "R", limit=1e100),
            _last_axis(origin, "origin", 3))


def from_frame(points: np.ndarray, R: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_frame`: frame coordinates to world points.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Frame coordinates.
    R : ndarray, shape (3, 3)
        Frame axes as columns, world coordinates.
    origin : ndarray, shape (3,) or (..., 3)
        Frame origin, world coordinates (several broadcast against ``points``).

    Returns
    -------
    ndarray, shape (..., 3)
        World points ``p R' + origin``.

    Raises
    ------
    ValueError
        Naming the argument: not finite, or not of the shapes above.
    """
    points, R, origin = _frame_args(points, R, origin)
    return points @ R.T + origin


def approach_frame(start: object, goal: object, approach: object) -> np.ndarray:
    """Rotation of the thesis' approach frame [1]_ (axes as columns, world coordinates).

    Parameters
    ----------
    start, goal : array_like, shape (3,)
        Start ``s`` and goal ``g`` of the reach, metres.
    approach : array_like, shape (3,)
        Desired approach direction ``a`` (need not be normalised).

    Returns
    -------
    ndarray, shape (3, 3)
        Columns ``X`` (along ``a``), ``Y`` (perpendicular to ``X``, towards ``g`` from ``s``) and
        ``Z = X x Y``. When ``g - s`` is parallel to ``a`` any perpendicular ``Y`` is used.

    Raises
    ------
    ValueError
        If an argument is not a finite (3,) array or ``approach`` is zero.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact
       Distributions", PhD thesis, TU Darmstadt, 2015, figure 2.4.

    Examples
    --------
    >>> import numpy as np
    >>> from models.dmp import approach_frame
    >>> R = approach_frame([0.0, 0.0, 0.0], [1.0, 1.0, 0.0], approach=[1.0, 0.0, 0.0])
    >>> R + 0.0
    array([[1., 0., 0.],
           [0., 1., 0.],
           [0., 0., 1.]])
    """
    s = check_magnitude(check_array(start, "start", shape=(3,)), "start")
    g = check_magnitude(check_array(goal, "goal", shape=(3,)), "goal")
    a = check_magnitude(check_array(approach, "approach", shape=(3,)), "approach")
    na = np.linalg.norm(a)
    if na < 1e-12:
        raise ValueError("approach must be a non-zero direction of shape (3,)")
    x = a / na
    d = g - s
    y = d - x * (x @ d)
    if np.linalg.norm(y) < 1e-9 * max(1.0, np.linalg.norm(d)):
        helper = np.eye(3)[int(np.argmin(np.abs(x)))]
        y = helper - x * (x @ helper)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])
