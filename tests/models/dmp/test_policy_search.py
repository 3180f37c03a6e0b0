"""Episodic REPS on a DMP via-point task whose optimum is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.dmp import EpisodicREPS, ViaPointTask, reps_weights


@pytest.fixture(scope="module")
def task() -> ViaPointTask:
    return ViaPointTask()


def test_the_known_optimum_is_right(task: ViaPointTask) -> None:
    assert_allclose(task(task.w_star[None])[0], task.r_star, rtol=1e-8)
    assert task.r_star == pytest.approx(-0.4, rel=1e-6)
    assert task(task.w0[None])[0] == pytest.approx(-4.0, rel=1e-6)
    # a perturbation of the optimum is worse in every direction
    rng = np.random.default_rng(0)
    for _ in range(5):
        d = rng.normal(size=10) * 5.0
        assert task((task.w_star + d)[None])[0] < task.r_star


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reps_reaches_the_via_point_optimum_within_5_percent_in_50_iterations(task, seed):
    std = np.linalg.norm(task.w_star - task.w0)
    reps = EpisodicREPS(epsilon=0.5, n_samples=100, n_iterations=50, init_std=std,
                        random_state=seed)  # fmt: skip
    reps.fit(task, task.w0)
    final = reps.mean_returns_[-1]
    assert final >= task.r_star - 0.05 * abs(task.r_star), (final, task.r_star)
    assert final <= task.r_star + 1e-9
    assert reps.mean_returns_[0] == pytest.approx(-4.0, rel=1e-6)
    assert len(reps.mean_returns_) == 51
    via = task.via(reps.mean_[None])[0]
    assert abs(via - task.via(task.w_star[None])[0]) < 0.02


def test_same_seed_same_result(task) -> None:
    kw = dict(epsilon=0.5, n_samples=20, n_iterations=3, init_std=50.0)
    a = EpisodicREPS(**kw, random_state=3).fit(task, task.w0)
    b = EpisodicREPS(**kw, random_state=np.random.default_rng(3)).fit(task, task.w0)
    assert_allclose(a.mean_, b.mean_)
    assert a.sample(4, random_state=1).shape == (4, 10)


def test_reps_weights_respect_the_kl_bound(rng: np.random.Generator) -> None:
    R = rng.normal(size=200) * 3.0
    for eps in (0.1, 0.5, 1.0):
        w, eta = reps_weights(R, eps)
        assert_allclose(w.sum(), 1.0)
        kl = np.sum(w * np.log(len(R) * w + 1e-300))
        assert kl <= eps * 1.02
        assert kl >= eps * 0.9  # the bound is active for spread-out returns
        assert eta > 0
    w, _ = reps_weights(np.ones(5), 1.0)  # equal returns: uniform weights
    assert_allclose(w, 0.2)


def test_bad_input(task) -> None:
    with pytest.raises(ValueError, match=r"rollout must return shape \(1,\) for a batch of 1"):
        EpisodicREPS(n_samples=4, n_iterations=1).fit(lambda W: np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="NaN"):
        EpisodicREPS(n_samples=4, n_iterations=1).fit(lambda W: np.full(len(W), np.nan),
                                                       np.zeros(2))  # fmt: skip
    with pytest.raises(ValueError, match="epsilon must be > 0"):
        reps_weights(np.arange(3.0), 0.0)
    with pytest.raises(ValueError, match=r"init_std must be a scalar or have shape \(2,\)"):
        EpisodicREPS(init_std=np.ones(3)).fit(lambda W: np.zeros(len(W)), np.zeros(2))
    with pytest.raises(ValueError, match="not fitted"):
        EpisodicREPS().sample(3)
