"""Seed Table 5.1 / Fig. 5.1: policy evaluation on s' = 0.95 s + w (work in progress).

The reward and discount are fixed here before any method was run (commit history shows it).
"""

from __future__ import annotations

import numpy as np

# --- Problem definition, fixed before any method was run ------------------------------------
#: Reward: three Gaussians on [0, 1] (centre, width, height). The seed only says "three
#: Gaussians" (Fig. 5.1, black line); these numbers are our choice.
REWARD_CENTRES = np.array([0.15, 0.5, 0.85])
REWARD_WIDTHS = np.array([0.05, 0.07, 0.04])
REWARD_HEIGHTS = np.array([1.0, 1.5, 2.0])
#: Discount: not stated in seed 5.4; our choice.
GAMMA = 0.9
DRIFT = 0.95
NOISE_STD = 0.025


def reward(s: np.ndarray) -> np.ndarray:
    """The benchmark reward r(s), any shape -> same shape."""
    s = np.asarray(s, dtype=float)[..., None]
    z = (s - REWARD_CENTRES) / REWARD_WIDTHS
    return np.sum(REWARD_HEIGHTS * np.exp(-0.5 * z**2), axis=-1)
