import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.npdp import NPDP, LinearGaussianTask, error_summary, tune_and_evaluate


def _linear_data(rng, n=300, m=None):
    s = rng.uniform(0.0, 1.0, (n, 1))
    if m is None:
        ns = 0.95 * s + 0.025 * rng.standard_normal((n, 1))
    else:
        ns = 0.95 * s[:, None, :] + 0.025 * rng.standard_normal((n, m, 1))
    r = np.exp(-0.5 * ((s[:, 0] - 0.5) / 0.07) ** 2)
    return s, r, ns


def _mixed_data(rng, n=200):
    """2 continuous dims + one discrete phase in {0, 1, 2}."""
    x = rng.uniform(-1, 1, (n, 2))
    ph = rng.integers(0, 3, n).astype(float)
    s = np.column_stack([x, ph])
    nx = 0.9 * x + 0.05 * rng.standard_normal((n, 2))
    nph = np.minimum(ph + rng.integers(0, 2, n), 2)
    ns = np.column_stack([nx, nph])
    r = x[:, 0] + ph
    return s, r, ns


@pytest.mark.parametrize("p_method", ["auto", "quadrature", "grid", "sampling", "approx"])
@pytest.mark.parametrize("solver", ["dense", "sparse"])
def test_constant_reward_gives_c_over_one_minus_gamma(rng, p_method, solver):
    s, _, ns = _linear_data(rng)
    m = NPDP(0.05, 0.8, p_method=p_method, solver=solver, random_state=0)
    m.fit(s, np.full(len(s), 2.5), ns)
    assert_allclose(m.value(np.linspace(-0.2, 1.2, 57)[:, None]), 2.5 / 0.2, rtol=1e-8)
    assert_allclose(np.asarray(m.P_.sum(axis=1)).ravel(), 1.0, atol=1e-12)


def test_constant_reward_mixed_discrete(rng):
    s, _, ns = _mixed_data(rng)
    for solver in ("dense", "sparse"):
        m = NPDP([0.2, 0.3], 0.9, discrete_dims=[2], solver=solver).fit(s, np.ones(len(s)), ns)
        assert_allclose(m.value(s[:20]), 10.0, rtol=1e-8)
        assert_allclose(np.asarray(m.P_.sum(axis=1)).ravel(), 1.0, atol=1e-12)


def test_gamma_zero_is_nadaraya_watson_of_rewards(rng):
    s, r, ns = _linear_data(rng)
    h = 0.04
    q = np.linspace(0, 1, 31)[:, None]
    k = np.exp(-0.5 * ((q - s[:, 0]) / h) ** 2)
    m = NPDP(h, 0.0, solver="dense").fit(s, r, ns)
    assert_allclose(m.value(q), k @ r / k.sum(1), rtol=1e-10)
    assert_allclose(m.theta_, r, rtol=1e-12)
    # default (factored, kernels truncated at 4 bandwidths): same up to the truncation
    m = NPDP(h, 0.0).fit(s, r, ns)
    assert m.solver_ == "sparse"
    assert_allclose(m.value(q), k @ r / k.sum(1), atol=1e-3)
    assert_allclose(m.theta_, r, atol=1e-8)  # Krylov tolerance relative to |r|


def _tabular_values(s, r, ns, n_states, gamma):
    P = np.zeros((n_states, n_states))
    rbar = np.zeros(n_states)
    for a in range(n_states):
        sel = s == a
        rbar[a] = r[sel].mean()
        P[a] = np.bincount(ns[sel], minlength=n_states) / sel.sum()
    return np.linalg.solve(np.eye(n_states) - gamma * P, rbar)


@pytest.mark.parametrize("solver", ["dense", "sparse"])
def test_purely_discrete_state_space_is_tabular_dp(rng, solver):
    n_states, n = 5, 400
    s = rng.integers(0, n_states, n)
    ns = (s + rng.integers(-1, 2, n)) % n_states
    r = np.sin(s) + 0.3 * rng.standard_normal(n)
    v = _tabular_values(s, r, ns, n_states, 0.85)
    m = NPDP(1.0, 0.85, discrete_dims=[0], solver=solver)
    m.fit(s[:, None].astype(float), r, ns[:, None].astype(float))
    assert_allclose(m.value(np.arange(n_states, dtype=float)[:, None]), v, rtol=1e-9, atol=1e-9)


def test_sampled_next_states_are_the_empirical_psi(rng):
    s, r, ns = _linear_data(rng, n=120, m=6)
    m = NPDP(0.05, 0.9).fit(s, r, ns)
    # P row i is the mean of the normalised kernel weights at the m samples
    w = m.weights(ns.reshape(-1, 1)).reshape(120, 6, 120).mean(axis=1)
    assert_allclose(m.P_, w, rtol=1e-10, atol=1e-14)  # empirical psi: dense path
    assert_allclose(m.P_.sum(1), 1.0, atol=1e-12)


def test_quadrature_methods_agree_and_approx_error_is_measured(rng):
    s, r, ns = _linear_data(rng)
    kw = dict(solver="dense")
    ref = NPDP(0.03, 0.9, p_method="quadrature", n_quadrature=48, **kw).fit(s, r, ns)
    grid = NPDP(0.03, 0.9, p_method="grid", **kw).fit(s, r, ns)
    gh8 = NPDP(0.03, 0.9, p_method="quadrature", n_quadrature=8, **kw).fit(s, r, ns)
    approx = NPDP(0.03, 0.9, p_method="approx", **kw).fit(s, r, ns)
    err = lambda a: np.abs(a.P_ - ref.P_).sum(1).max()  # noqa: E731
    assert err(grid) < 1e-5
    assert err(gh8) < 5e-3
    # the closed-form approximation is an order of magnitude (or more) worse
    assert err(approx) > 10 * err(gh8)


def test_sparse_matches_dense(rng):
    s, r, ns = _linear_data(rng, n=600)
    d = NPDP(0.03, 0.9, p_method="quadrature", solver="dense").fit(s, r, ns)
    sp_ = NPDP(0.03, 0.9, p_method="quadrature", solver="sparse", truncate=5.0).fit(s, r, ns)
    assert sp_.solver_ == "sparse" and d.solver_ == "dense"
    assert sp_.P_.nnz < 0.5 * 600**2
    assert_allclose(sp_.theta_, d.theta_, atol=1e-3)
    q = np.linspace(0, 1, 21)[:, None]
    assert_allclose(sp_.value(q), d.value(q), atol=1e-3)


def test_sparse_factored_grid_matches_dense_grid(rng):
    from models.npdp import FactoredTransition

    s, r, ns = _mixed_data(rng, n=150)
    ns3 = np.repeat(ns[:, None, :], 3, axis=1)
    ns3[:, :, :2] += 0.05 * rng.standard_normal((150, 3, 2))
    term = np.zeros((150, 3), dtype=bool)
    term[:40, 0] = True
    kw = dict(discrete_dims=[2], next_state_bandwidth=0.15)
    d = NPDP([0.2, 0.3], 0.9, p_method="grid", **kw).fit(s, r, ns3, terminal=term)
    f = NPDP([0.2, 0.3], 0.9, solver="sparse", truncate=5.0, **kw).fit(s, r, ns3, terminal=term)
    assert isinstance(f.P_, FactoredTransition)
    assert_allclose(f.P_.toarray(), d.P_, atol=1e-4)
    assert_allclose(f.P_.sum(axis=1), d.P_.sum(1), atol=1e-12)
    assert_allclose(f.P_.sum(axis=1)[:40], 2.0 / 3.0, atol=1e-12)
    assert_allclose(f.theta_, d.theta_, atol=1e-3)
    assert_allclose(f.value(s[:50]), d.value(s[:50]), atol=1e-3)


def test_terminal_transitions_lose_mass(rng):
    s, r, ns = _linear_data(rng, n=100, m=4)
    term = np.zeros((100, 4), dtype=bool)
    term[:10, :2] = True
    term[10:20] = True
    m = NPDP(0.05, 0.9).fit(s, r, ns, terminal=term)
    rows = m.P_.sum(1)
    assert_allclose(rows[:10], 0.5, atol=1e-12)
    assert_allclose(rows[10:20], 0.0, atol=1e-12)
    assert_allclose(rows[20:], 1.0, atol=1e-12)
    assert_allclose(m.theta_[10:20], r[10:20], rtol=1e-12)


def test_same_seed_same_result(rng):
    s, r, ns = _linear_data(rng)
    a = NPDP(0.04, 0.9, p_method="sampling", random_state=7).fit(s, r, ns)
    b = NPDP(0.04, 0.9, p_method="sampling", random_state=7).fit(s, r, ns)
    c = NPDP(0.04, 0.9, p_method="sampling", random_state=8).fit(s, r, ns)
    assert_array_equal(a.theta_, b.theta_)
    assert not np.array_equal(a.theta_, c.theta_)


def test_value_matches_exact_dense_grid_solution(rng):
    """With many samples NPDP approaches the true value of s' = 0.95 s + w."""
    n, gamma = 3000, 0.8
    s = rng.uniform(-0.2, 1.2, (n, 1))
    ns = 0.95 * s + 0.025 * rng.standard_normal((n, 1))
    rfun = lambda x: np.exp(-0.5 * ((x - 0.5) / 0.1) ** 2)  # noqa: E731
    m = NPDP(0.02, gamma, next_state_bandwidth=0.01, solver="sparse").fit(s, rfun(s[:, 0]), ns)
    g = np.linspace(-0.6, 1.6, 1500)
    T = np.exp(-0.5 * ((g[None, :] - 0.95 * g[:, None]) / 0.025) ** 2)
    T /= T.sum(1, keepdims=True)
    v = np.linalg.solve(np.eye(len(g)) - gamma * T, rfun(g))
    q = np.linspace(0.1, 0.9, 41)
    assert np.max(np.abs(m.value(q[:, None]) - np.interp(q, g, v))) < 0.1 * v.max()


def test_save_load_roundtrip(rng, tmp_path):
    s, r, ns = _mixed_data(rng)
    m = NPDP([0.2, 0.3], 0.9, discrete_dims=[2]).fit(s, r, ns)
    path = m.save(tmp_path / "npdp")
    m2 = NPDP.load(path)
    assert_allclose(m2.value(s[:30]), m.value(s[:30]), rtol=1e-12)


def test_unseen_discrete_value(rng):
    s, r, ns = _mixed_data(rng)
    ns[0, 2] = 7.0
    with pytest.raises(ValueError, match="next_states"):
        NPDP(0.3, 0.9, discrete_dims=[2]).fit(s, r, ns)
    m = NPDP(0.3, 0.9, discrete_dims=[2], unmatched="terminal").fit(s, r, ns)
    assert_allclose(m.P_[0].sum(), 0.0)
    with pytest.raises(ValueError, match="states"):
        m.value(np.array([[0.0, 0.0, 9.0]]))


@pytest.mark.parametrize(
    ("kwargs", "args", "match"),
    [
        ({}, "short_rewards", "rewards"),
        ({}, "short_next", "next_states"),
        ({}, "nan_states", "states"),
        ({}, "inf_rewards", "rewards"),
        ({"gamma": 1.0}, None, "gamma"),
        ({"gamma": -0.1}, None, "gamma"),
        ({"bandwidth": 0.0}, None, "bandwidth"),
        ({"bandwidth": -1.0}, None, "bandwidth"),
        ({"next_state_bandwidth": 0.0}, None, "next_state_bandwidth"),
        ({}, "empty", "states"),
        ({"discrete_dims": [3]}, None, "discrete_dims"),
        ({"discrete_dims": [-1]}, None, "discrete_dims"),
        ({}, "bad_next_dim", "next_states"),
        ({}, "bad_terminal", "terminal"),
    ],
)
def test_bad_input_raises_naming_argument(rng, kwargs, args, match):
    s, r, ns = _linear_data(rng, n=20)
    s = np.column_stack([s, s])
    ns = np.column_stack([ns, ns])
    term = None
    if args == "short_rewards":
        r = r[:-1]
    elif args == "short_next":
        ns = ns[:-1]
    elif args == "nan_states":
        s[3, 0] = np.nan
    elif args == "inf_rewards":
        r[2] = np.inf
    elif args == "empty":
        s, r, ns = s[:0], r[:0], ns[:0]
    elif args == "bad_next_dim":
        ns = ns[:, :1]
    elif args == "bad_terminal":
        term = np.zeros(5, dtype=bool)
    params = {"bandwidth": 0.1, "gamma": 0.9, **kwargs}
    with pytest.raises(ValueError, match=match):
        NPDP(params.pop("bandwidth"), params.pop("gamma"), **params).fit(s, r, ns, terminal=term)


def test_far_queries_are_finite_nearest_kernel(rng):
    """Far from every kernel the normalisation stays exact (no 0/0): the nearest sample wins."""
    s, r, ns = _linear_data(rng)
    for solver in ("dense", "sparse"):
        m = NPDP(0.01, 0.9, solver=solver).fit(s, r, ns)
        v = m.value(np.array([[50.0], [-50.0]]))
        assert_allclose(v, m.theta_[[np.argmax(s[:, 0]), np.argmin(s[:, 0])]], rtol=1e-12)


def _bench():
    return LinearGaussianTask()


def test_benchmark_ground_truths_agree():
    b = _bench()
    g, v = b.dense_grid_value(1200)
    mc, se, n_traj = b.monte_carlo_value(10_000)
    assert n_traj >= 10_000
    z = (mc - np.interp(b.eval_grid, g, v)) / se
    assert np.mean(z**2) < 2.0  # agreement up to Monte Carlo noise


@pytest.mark.slow
def test_benchmark_quick_run_npdp_beats_histogram():
    res = tune_and_evaluate(_bench(), n_eval=10, n_tune=3, n_mc=20_000, n_nodes=1500)
    summ = error_summary(res["errors_mc"])
    assert summ["NPDP"]["E_unif"][0] < summ["DSDP"]["E_unif"][0]
    assert set(res["chosen"]) == {"NPDP", "LSTD", "KTD", "DSDP", "NPDP (closed-form P approx.)"}
