"""The robot's own vibration at the tactile sensor: the data-set protocol's rule 4.

:func:`robot_vibration` computes, from the arm's simulated joint velocities of one pass, a
torque-ripple hum per joint whose frequency follows the joint's speed (so the same task-space
movement gives nearly the same hum on every pass) and joint noise proportional to the summed joint
speed, both at unit level. :func:`robot_scales` is the level rule that scales them so that at
robot level 1 their rms at the sensor output equals the median texture rms. The in-loop
counterpart is ``systems.tactile.MotionVibration``.
"""

from __future__ import annotations

import numpy as np

from diagrams.tactile._dataset_plan import DatasetConfig
from models.validation import check_array, check_positive_scalar, check_scalar

__all__ = ["FADE_SPEED", "robot_scales", "robot_vibration"]

#: Joint speed (rad/s) at which a joint's hum reaches its full amplitude (it fades in linearly
#: below); also the speed above which :func:`robot_vibration` counts the arm as moving.
FADE_SPEED = 0.05


def robot_vibration(config: DatasetConfig, t_joint: np.ndarray, qdot: np.ndarray, n: int,
                    period: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, dict]:
    """The robot's own vibration of one pass, from its joint velocities (unit levels).

    Per joint ``j`` a torque-ripple hum at ``f_j(t) = hum_hz_per_rad_s * |qdot_j(t)|`` (phase
    integrated along the motion, random start phase) with harmonics of relative amplitudes
    ``hum_harmonics``, its amplitude fading in with the joint's speed (``min(|qdot_j| /
    FADE_SPEED, 1)``, :data:`FADE_SPEED` rad/s), the pass's hum level x U(1 -+
    ``hum_level_spread``); and joint noise: white noise times the summed joint speed (rad/s),
    the pass's level x a log-normal factor (``joint_noise_spread``). Both are force-equivalents
    at the sensor input in arbitrary units: the data set scales them by its level rule
    (:func:`diagrams.tactile.build_dataset`).

    Parameters
    ----------
    config : DatasetConfig
        The robot model's parameters.
    t_joint : ndarray, shape (T,)
        Times of the joint velocities (s), increasing.
    qdot : ndarray, shape (T, n_joints)
        The arm's joint velocities (rad/s) during the pass, as simulated.
    n : int
        Number of sensor samples (>= 1).
    period : float
        Sensor sample period (s, > 0).
    rng : numpy.random.Generator
        Draws the phases, the pass's levels and the noise.

    Returns
    -------
    hum, noise : ndarray, shape (n,)
        Force-equivalents at the sensor input (arbitrary units).
    meta : dict
        ``hum_level``, ``joint_noise_level`` (the pass's factors) and ``hum_hz_mean``: the mean
        fundamental (Hz) of the fastest joint over the samples where some joint exceeds
        :data:`FADE_SPEED`, 0 if none.

    Raises
    ------
    ValueError
        If ``qdot`` is not a finite 2-D array with at least one row and one joint, ``t_joint``
        not a finite 1-D array of ``qdot.shape[0]`` times, ``n`` not an integer >= 1 or
        ``period`` not a finite number > 0.
    TypeError
        If ``n`` or ``period`` is not a real number.
    """
    qdot = check_array(qdot, "qdot", ndim=2, min_rows=1)
    if qdot.shape[1] < 1:
        raise ValueError(f"qdot must have at least one joint (column), got shape {qdot.shape}")
    t_joint = check_array(t_joint, "t_joint", shape=(qdot.shape[0],))
    n = check_scalar(n, "n", kind=int, low=1)
    period = check_positive_scalar(period, "period")
    t = np.arange(n) * period
    qd = np.column_stack([np.interp(t, t_joint, qdot[:, j]) for j in range(qdot.shape[1])])
    speed = np.abs(qd)
    freq = config.hum_hz_per_rad_s * speed  # (n, J)
    phase = 2 * np.pi * np.cumsum(freq, axis=0) * period + rng.uniform(0, 2 * np.pi, qd.shape[1])
    fade = np.minimum(speed / FADE_SPEED, 1.0)
    hum = np.zeros(n)
    for k, a in enumerate(config.hum_harmonics):
        extra = rng.uniform(0, 2 * np.pi, qd.shape[1])
        hum += a * (fade * np.sin((k + 1) * phase + extra)).sum(axis=1)
    hum_level = float(rng.uniform(1 - config.hum_level_spread, 1 + config.hum_level_spread))
    noise_level = float(np.exp(config.joint_noise_spread * rng.standard_normal()))
    noise = speed.sum(axis=1) * rng.standard_normal(n)
    moving = speed.max(axis=1) > FADE_SPEED
    f_top = freq.max(axis=1)
    meta = {"hum_level": hum_level, "joint_noise_level": noise_level,
            "hum_hz_mean": float(f_top[moving].mean()) if moving.any() else 0.0}
    return hum_level * hum, noise_level * noise, meta


def robot_scales(texture: np.ndarray, hum: np.ndarray, noise: np.ndarray,
                 hum_power_share: float) -> tuple[float, float, float]:
    """The level rule: scales of the hum and the joint noise at robot level 1.

    At level 1 the robot vibration's mean power at the sensor output (over all kept samples)
    equals the squared median over regions of the texture signal's rms; the hum carries
    ``hum_power_share`` of it, the joint noise the rest.

    Parameters
    ----------
    texture, hum, noise : ndarray, shape (n_regions, n_samples)
        Noise-free sensor signals (N) and the robot's hum and noise through the sensor (unit
        levels, arbitrary units), all of the same shape.
    hum_power_share : float
        The hum's share of the robot vibration's power, in [0, 1].

    Returns
    -------
    hum_scale : float
        Factor (N per unit of ``hum``) of the hum at robot level 1; 0 when ``hum``'s power is
        0.
    noise_scale : float
        Factor (N per unit of ``noise``) of the joint noise at robot level 1; 0 when
        ``noise``'s power is 0.
    texture_rms : float
        Median over the rows of ``texture`` of its rms (N).

    Raises
    ------
    ValueError
        If ``texture``, ``hum`` or ``noise`` is not a finite 2-D array, they differ in shape,
        or ``hum_power_share`` is not a number in [0, 1].
    TypeError
        If ``hum_power_share`` is not a real number.
    """
    texture = check_array(texture, "texture", ndim=2)
    hum = check_array(hum, "hum", ndim=2)
    noise = check_array(noise, "noise", ndim=2)
    for name, arr in (("hum", hum), ("noise", noise)):
        if arr.shape != texture.shape:
            raise ValueError(f"{name} must have the shape of texture {texture.shape}, "
                             f"got {arr.shape}")
    hum_power_share = check_scalar(hum_power_share, "hum_power_share", low=0.0, high=1.0)
    texture_rms = float(np.median(np.sqrt(np.mean(np.square(texture, dtype=float), axis=1))))
    p_hum = float(np.mean(np.square(hum, dtype=float)))
    p_noise = float(np.mean(np.square(noise, dtype=float)))
    hum_scale = texture_rms * np.sqrt(hum_power_share / p_hum) if p_hum > 0 else 0.0
    noise_scale = texture_rms * np.sqrt((1 - hum_power_share) / p_noise) if p_noise > 0 else 0.0
    return float(hum_scale), float(noise_scale), texture_rms
