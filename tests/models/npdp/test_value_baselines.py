import numpy as np
import pytest
from numpy.testing import assert_allclose

from models.npdp import DSDP, KTD, LSTD, NPDP, rbf_features


def _data(rng, n=400, m=None):
    s = rng.uniform(0.0, 1.0, (n, 1))
    shape = (n, 1) if m is None else (n, m, 1)
    base = s if m is None else s[:, None, :]
    ns = 0.95 * base + 0.025 * rng.standard_normal(shape)
    r = np.exp(-0.5 * ((s[:, 0] - 0.5) / 0.1) ** 2)
    return s, r, ns


def _true_value(q, gamma, reward):
    g = np.linspace(-0.6, 1.6, 1500)
    T = np.exp(-0.5 * ((g[None, :] - 0.95 * g[:, None]) / 0.025) ** 2)
    T /= T.sum(1, keepdims=True)
    v = np.linalg.solve(np.eye(len(g)) - gamma * T, reward(g))
    return np.interp(q, g, v)


@pytest.mark.parametrize("model", [LSTD(0.9, 12), DSDP(0.9, 8)])
def test_constant_reward(rng, model):
    s, _, ns = _data(rng, m=3)
    model.fit(s, np.full(len(s), 1.5), ns)
    assert_allclose(model.value(np.linspace(0, 1, 17)[:, None]), 15.0, rtol=1e-8)


def test_lstd_gamma_zero_is_least_squares_on_features(rng):
    s, r, ns = _data(rng)
    m = LSTD(0.0, 10, width_factor=1.5).fit(s, r, ns)
    phi = rbf_features(s, m.centres_, m.widths_)
    coef = np.linalg.lstsq(phi, r, rcond=None)[0]
    assert_allclose(m.theta_, coef, rtol=1e-6, atol=1e-8)
    assert_allclose(rbf_features(s, m.centres_, m.widths_).sum(1), 1.0)


def test_ktd_gamma_zero_is_kernel_ridge(rng):
    from sklearn.kernel_ridge import KernelRidge

    s, r, ns = _data(rng, n=150)
    h, lam = 0.05, 0.1
    m = KTD(h, 0.0, regularization=lam).fit(s, r, ns)
    kr = KernelRidge(alpha=lam, kernel="rbf", gamma=1.0 / (2 * h * h)).fit(s, r)
    q = np.linspace(0, 1, 23)[:, None]
    assert_allclose(m.value(q), kr.predict(q), rtol=1e-8, atol=1e-10)


def test_ktd_unregularised_satisfies_sample_bellman_equation(rng):
    """Seed 5.3.2: K theta = r + gamma K' theta, i.e. theta = (K - gamma K')^-1 r."""
    s, r, ns = _data(rng, n=60)
    m = KTD(0.01, 0.8, regularization=0.0).fit(s, r, ns)  # well-conditioned K
    assert_allclose(m.value(s), r + 0.8 * m.value(ns), rtol=1e-6, atol=1e-6)


def test_dsdp_is_npdp_on_discrete_states(rng):
    """Seed 5.3.3: on a discrete state space DSDP and NPDP compute the same values."""
    n = 500
    s = rng.integers(0, 6, n).astype(float)
    ns = np.clip(s + rng.integers(-1, 2, n), 0, 5).astype(float)
    r = np.cos(s) + 0.2 * rng.standard_normal(n)
    dsdp = DSDP(0.9, 6, bounds=[-0.5, 5.5]).fit(s[:, None], r, ns[:, None])
    npdp = NPDP(1.0, 0.9, discrete_dims=[0]).fit(s[:, None], r, ns[:, None])
    q = np.arange(6, dtype=float)[:, None]
    assert_allclose(dsdp.value(q), npdp.value(q), rtol=1e-9)


def test_dsdp_empty_bins_map_to_nearest_occupied(rng):
    s = np.concatenate([rng.uniform(0, 0.3, 50), rng.uniform(0.7, 1.0, 50)])[:, None]
    ns = s.copy()
    r = (s[:, 0] > 0.5).astype(float)
    m = DSDP(0.5, 10, bounds=[0, 1]).fit(s, r, ns)
    assert_allclose(np.asarray(m.P_).sum(1), 1.0)
    assert_allclose(m.value(np.array([[0.42], [0.58]])), [0.0, 2.0])


@pytest.mark.parametrize(
    ("model", "tol"),
    [(LSTD(0.8, 15), 0.15), (KTD(0.05, 0.8, regularization=0.1), 0.25), (DSDP(0.8, 20), 0.3)],
)
def test_baselines_approach_true_value(rng, model, tol):
    rew = lambda x: np.exp(-0.5 * ((x - 0.5) / 0.1) ** 2)  # noqa: E731
    s = rng.uniform(0.0, 1.0, (1500, 1))
    ns = 0.95 * s + 0.025 * rng.standard_normal((1500, 1))
    model.fit(s, rew(s[:, 0]), ns)
    q = np.linspace(0.1, 0.9, 33)
    v = _true_value(q, 0.8, rew)
    assert np.max(np.abs(model.value(q[:, None]) - v)) < tol * v.max()


@pytest.mark.parametrize(
    ("factory", "bad", "match"),
    [
        (lambda: LSTD(1.0), None, "gamma"),
        (lambda: KTD(0.1, -0.5), None, "gamma"),
        (lambda: KTD(0.0, 0.5), None, "bandwidth"),
        (lambda: KTD(0.1, 0.5, regularization=-1.0), None, "regularization"),
        (lambda: LSTD(0.5, 0), None, "n_features"),
        (lambda: DSDP(0.5, 2.5), None, "n_bins"),
        (lambda: LSTD(0.5, 5, bounds=[1.0, 0.0]), None, "bounds"),
        (lambda: DSDP(0.5), "short", "rewards"),
        (lambda: KTD(0.1, 0.5), "nan", "next_states"),
        (lambda: LSTD(0.5), "empty", "states"),
    ],
)
def test_bad_input(rng, factory, bad, match):
    s, r, ns = _data(rng, n=30)
    if bad == "short":
        r = r[:-2]
    elif bad == "nan":
        ns[4, 0] = np.nan
    elif bad == "empty":
        s, r, ns = s[:0], r[:0], ns[:0]
    with pytest.raises(ValueError, match=match):
        factory().fit(s, r, ns)
