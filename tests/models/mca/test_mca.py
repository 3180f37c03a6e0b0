"""MCA, uMCA, WMCA, kernel and m-modality versions on synthetic weakly paired data."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from scipy.linalg import subspace_angles

from models.mca import (
    MCA,
    KernelMCA,
    KernelMeanMCA,
    KernelWeaklyPairedMCA,
    MeanMCA,
    MultiModalMCA,
    WeaklyPairedMCA,
    annealing_schedule,
    center_kernel,
    mca_directions,
)


def _bases(rng, d, dp, k, n_nuisance=4):
    a = np.linalg.qr(rng.standard_normal((d, k)))[0]
    b = np.linalg.qr(rng.standard_normal((dp, k)))[0]
    # Nuisance directions orthogonal to the shared ones.
    nx = np.linalg.qr(np.hstack([a, rng.standard_normal((d, n_nuisance))]))[0][:, k:]
    ny = np.linalg.qr(np.hstack([b, rng.standard_normal((dp, n_nuisance))]))[0][:, k:]
    return a, b, nx, ny


def two_views(rng, n, d=30, dp=20, k=3, nuisance_std=2.0, noise_std=0.1):
    """Views sharing a k-dim unit-variance signal, each with a larger-variance own nuisance."""
    a, b, nx, ny = _bases(rng, d, dp, k)
    z = rng.standard_normal((n, k))
    x = z @ a.T + nuisance_std * rng.standard_normal((n, 4)) @ nx.T
    y = z @ b.T + nuisance_std * rng.standard_normal((n, 4)) @ ny.T
    x += noise_std * rng.standard_normal(x.shape) + 5.0  # offset: the methods must centre
    y += noise_std * rng.standard_normal(y.shape) - 3.0
    return x, y, a, b


def mixed_groups(rng, n, group_size):
    """Groups of consecutive samples and a within-group shuffle of the second view."""
    groups = np.repeat(np.arange(n // group_size), group_size)
    perm = np.concatenate([rng.permutation(np.flatnonzero(groups == h))
                           for h in range(n // group_size)])
    return groups, perm


def test_mca_recovers_shared_subspace_where_pca_does_not():
    rng = np.random.default_rng(0)
    x, y, a, b = two_views(rng, n=20000)
    m = MCA(n_components=3).fit(x, y)
    assert np.degrees(subspace_angles(m.x_weights_, a)).max() < 5.0
    assert np.degrees(subspace_angles(m.y_weights_, b)).max() < 5.0
    assert_allclose(m.x_weights_.T @ m.x_weights_, np.eye(3), atol=1e-10)
    pcs = np.linalg.svd(x - x.mean(0), full_matrices=False)[2][:3].T
    assert np.degrees(subspace_angles(pcs, a)).max() > 45.0
    xs, ys = m.transform(x, y)
    assert xs.shape == (20000, 3) and ys.shape == (20000, 3)
    # Covariance of the projected pairs equals the singular values (the maximised objective).
    assert_allclose(np.sum(xs * ys, axis=0), m.singular_values_, rtol=1e-8)


def test_mca_wide_data_uses_exact_low_rank_svd():
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal((20, 300)), rng.standard_normal((20, 50))
    u, v, s = mca_directions(a, b, 5)
    uu, ss, vt = np.linalg.svd(a.T @ b)
    assert_allclose(s, ss[:5], rtol=1e-10)
    assert_allclose(np.abs(np.sum(u * uu[:, :5], axis=0)), 1.0, atol=1e-8)
    assert_allclose(np.abs(np.sum(v * vt[:5].T, axis=0)), 1.0, atol=1e-8)


def test_umca_equals_mca_on_group_means_and_streams():
    rng = np.random.default_rng(2)
    x, y, a, _ = two_views(rng, n=600, nuisance_std=1.0)
    gx = rng.integers(0, 40, 600)
    gy = rng.permutation(gx)  # the same groups, different samples
    u = MeanMCA(n_components=3).fit(x, y, gx, gy)
    labels = np.unique(gx)
    mx = np.array([x[gx == h].mean(0) for h in labels]) - x.mean(0)
    my = np.array([y[gy == h].mean(0) for h in labels]) - y.mean(0)
    uu, ss, vt = np.linalg.svd(mx.T @ my)
    assert_allclose(u.singular_values_, ss[:3], rtol=1e-10)
    assert_allclose(np.abs(np.sum(u.x_weights_ * uu[:, :3], axis=0)), 1.0, atol=1e-8)
    # Streaming in three uneven batches gives the same result.
    s = MeanMCA(n_components=3)
    for lo, hi in ((0, 100), (100, 350), (350, 600)):
        s.partial_fit(x[lo:hi], y[lo:hi], gx[lo:hi], gy[lo:hi])
    assert_allclose(s.x_group_means_, u.x_group_means_, atol=1e-12)
    assert_allclose(s.x_mean_, u.x_mean_, atol=1e-12)
    assert_allclose(s.singular_values_, u.singular_values_, rtol=1e-10)
    assert_allclose(np.abs(s.x_weights_.T @ u.x_weights_), np.eye(3), atol=1e-8)
    assert len(s.pending_groups_) == 0
    # A group seen in one modality only is pending while streaming (fit raises instead).
    s.partial_fit(x[:5], y[:0], np.full(5, 99), gy[:0])
    assert s.pending_groups_.tolist() == [99]
    assert_allclose(s.singular_values_, u.singular_values_, rtol=1e-2)


def test_wmca_recovers_pairings_in_mixed_groups_and_objective_never_decreases():
    rng = np.random.default_rng(3)
    n, k = 400, 4
    x, y, a, b = two_views(rng, n=n, k=k, nuisance_std=0.5)
    groups, perm = mixed_groups(rng, n, group_size=5)
    yp, gy = y[perm], groups[perm]
    w = WeaklyPairedMCA(n_components=k).fit(x, yp, groups, gy)
    true_partner = np.argsort(perm)  # x row i is paired with yp row true_partner[i]
    accuracy = np.mean(true_partner[w.x_pairs_] == w.y_pairs_)
    assert accuracy >= 0.9, accuracy
    assert len(w.x_pairs_) == n
    assert np.degrees(subspace_angles(w.x_weights_, a)).max() < 10.0
    # Objective trace: the thesis's ten annealing levels 1, 0.9, ..., 0.1 (Algorithm 5 runs while
    # eta > 0), non-decreasing within each level.
    levels = np.unique(w.eta_trace_)
    assert_allclose(levels, np.arange(1, 11) / 10)
    for eta in levels:
        t = w.objective_trace_[w.eta_trace_ == eta]
        assert np.all(np.diff(t) >= -1e-9 * np.abs(t).max()), (eta, t)
    # Annealed to eta = 0 inclusive: the pairings are as good, and the hard pairing found is at
    # least as good as the true one for the true objective.
    w0 = WeaklyPairedMCA(n_components=k, anneal_to_zero=True).fit(x, yp, groups, gy)
    assert_allclose(np.unique(w0.eta_trace_), np.linspace(0, 1, 10))
    assert np.mean(true_partner[w0.x_pairs_] == w0.y_pairs_) >= 0.9
    xc, yc = x - x.mean(0), yp - yp.mean(0)
    s_true = mca_directions(xc, yc[true_partner], k)[2].sum()
    assert w0.objective_ >= s_true * (1 - 1e-9)


def test_wmca_returns_the_projection_of_its_last_annealing_level():
    """Algorithm 5 stops once eta reaches 0: W, W' are MCA of X' Pi Y with the last level's
    Pi = 0.1 Pi_bar + 0.9 Pi_a, Pi_bar holding 1 / min(n_h, n'_h) inside each group."""
    rng = np.random.default_rng(12)
    x, y, _, _ = two_views(rng, n=60, d=9, dp=7, k=2, nuisance_std=1.0)
    gx = np.repeat(np.arange(6), 10)
    y, gy = np.vstack([y, y[:30] + rng.normal(size=(30, 7))]), np.r_[gx, gx[:30]]  # n'_h = 10, 15
    w = WeaklyPairedMCA(n_components=2).fit(x, y, gx, gy)
    xc, yc = x - x.mean(0), y - y.mean(0)
    c_bar = sum(np.outer(xc[gx == h].sum(0), yc[gy == h].sum(0)) / 10.0 for h in range(6))
    c_assign = xc[w.x_pairs_].T @ yc[w.y_pairs_]
    u, s, vt = np.linalg.svd(0.1 * c_bar + 0.9 * c_assign)
    assert_allclose(np.abs(w.x_weights_.T @ u[:, :2]), np.eye(2), atol=1e-8)
    assert_allclose(np.abs(w.y_weights_.T @ vt[:2].T), np.eye(2), atol=1e-8)
    assert_allclose(w.objective_, s[:2].sum(), rtol=1e-10)
    # one x sample per pair, pairs inside their group, every x sample paired (n_h <= n'_h)
    assert_array_equal(np.sort(w.x_pairs_), np.arange(60))
    assert_array_equal(gx[w.x_pairs_], gy[w.y_pairs_])
    # the schedule itself
    assert_allclose(annealing_schedule(10), [1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1])
    assert_allclose(annealing_schedule(10, anneal_to_zero=True), np.linspace(1, 0, 10))
    assert_allclose(annealing_schedule(1), [1.0])
    with pytest.raises(ValueError, match="n_annealing_steps must be an integer >= 1"):
        WeaklyPairedMCA(2, n_annealing_steps=0).fit(x, y, gx, gy)


def test_wmca_with_single_samples_per_group_equals_mca():
    rng = np.random.default_rng(4)
    x, y, _, _ = two_views(rng, n=60)
    g = np.arange(60)
    w = WeaklyPairedMCA(n_components=2).fit(x, y, g, g)
    m = MCA(n_components=2).fit(x, y)
    assert_allclose(w.objective_, m.singular_values_.sum(), rtol=1e-10)
    assert_allclose(np.abs(w.x_weights_.T @ m.x_weights_), np.eye(2), atol=1e-8)


def test_kernel_versions_with_linear_kernel_equal_linear_versions():
    rng = np.random.default_rng(5)
    x, y, _, _ = two_views(rng, n=120, d=12, dp=8, k=2, nuisance_std=1.0)
    km = KernelMCA(n_components=2, kernel="linear").fit(x, y)
    m = MCA(n_components=2).fit(x, y)
    assert_allclose(km.singular_values_, m.singular_values_, rtol=1e-8)
    # W = X' A for linear kernels, and the projections agree.
    w = (x - x.mean(0)).T @ km.x_dual_coef_
    assert_allclose(np.abs(w.T @ m.x_weights_), np.eye(2), atol=1e-8)
    xs = km.transform(x[:7])
    assert_allclose(np.abs(xs), np.abs(m.transform(x[:7])), atol=1e-8)
    # A' K A = I (orthonormal in feature space).
    kc = center_kernel(x @ x.T)
    assert_allclose(km.x_dual_coef_.T @ kc @ km.x_dual_coef_, np.eye(2), atol=1e-8)
    g = np.repeat(np.arange(20), 6)
    ku = KernelMeanMCA(n_components=2, kernel="linear").fit(x, y, g, g)
    u = MeanMCA(n_components=2).fit(x, y, g, g)
    assert_allclose(ku.singular_values_, u.singular_values_, rtol=1e-8)
    kw = KernelWeaklyPairedMCA(n_components=2, kernel="linear").fit(x, y, g, g)
    lw = WeaklyPairedMCA(n_components=2).fit(x, y, g, g)
    assert_allclose(kw.objective_, lw.objective_, rtol=1e-6)


def test_kernel_mca_rbf_captures_nonlinear_shared_signal():
    rng = np.random.default_rng(6)
    n = 300
    t = rng.uniform(-2, 2, n)
    # View 1 sees t linearly; view 2 sees only t^2 (plus noise): linear MCA finds no covariance.
    x = np.c_[t, rng.standard_normal(n)]
    y = np.c_[t**2 + 0.05 * rng.standard_normal(n), rng.standard_normal(n)]
    k = KernelMCA(n_components=1, kernel="rbf", gamma=0.5).fit(x, y)
    xs, ys = k.transform(x, y)
    r_kernel = abs(np.corrcoef(xs[:, 0], ys[:, 0])[0, 1])
    lin = MCA(n_components=1).fit(x, y)
    lx, ly = lin.transform(x, y)
    r_linear = abs(np.corrcoef(lx[:, 0], ly[:, 0])[0, 1])
    assert r_kernel > 0.8, r_kernel
    assert r_kernel > r_linear + 0.3, (r_kernel, r_linear)


def test_multimodal_mca_reduces_to_mca_and_finds_a_shared_subspace():
    rng = np.random.default_rng(7)
    x, y, a, _ = two_views(rng, n=3000)
    mm = MultiModalMCA(n_components=3, pairing="full").fit([x, y])
    m = MCA(n_components=3).fit(x, y)
    assert_allclose(np.abs(mm.weights_[0].T @ m.x_weights_), np.eye(3), atol=1e-8)
    assert_allclose(mm.eigenvalues_, m.singular_values_, rtol=1e-8)
    # Three modalities weakly paired by group: uMCA's group means, shared 2-dim signal.
    n, g = 3000, 60
    groups = [rng.integers(0, g, n) for _ in range(3)]
    zg = rng.standard_normal((g, 2))
    views, bases = [], []
    for gi, d in zip(groups, (15, 10, 8), strict=True):
        basis = np.linalg.qr(rng.standard_normal((d, 2)))[0]
        bases.append(basis)
        views.append(zg[gi] @ basis.T + 1.0 * rng.standard_normal((n, d)))
    mm3 = MultiModalMCA(n_components=2, pairing="mean").fit(views, groups)
    for w, basis in zip(mm3.weights_, bases, strict=True):
        assert np.degrees(subspace_angles(w, basis)).max() < 10.0
    out = mm3.transform([views[0], None, views[2]])
    assert out[0].shape == (n, 2) and out[1] is None


def test_save_load_round_trip(tmp_path):
    rng = np.random.default_rng(8)
    x, y, _, _ = two_views(rng, n=100)
    g = np.repeat(np.arange(10), 10)
    for est in (MCA(2).fit(x, y), MeanMCA(2).fit(x, y, g, g),
                WeaklyPairedMCA(2).fit(x, y, g, g)):
        path = tmp_path / f"{type(est).__name__}.npz"
        est.save(path)
        back = type(est).load(path)
        assert_allclose(back.transform(x[:5]), est.transform(x[:5]))


def test_bad_input_raises_clear_errors():
    rng = np.random.default_rng(9)
    x, y = rng.standard_normal((20, 5)), rng.standard_normal((30, 4))
    gx, gy = np.repeat(np.arange(4), 5), np.repeat(np.arange(5), 6)
    with pytest.raises(ValueError, match="groups only in Y: \\[4\\]"):
        WeaklyPairedMCA(2).fit(x, y, gx, gy)
    with pytest.raises(ValueError, match="groups only in Y"):
        MeanMCA(2).fit(x, y, gx, gy)
    gy4 = np.repeat(np.arange(4), 8)[:30]
    with pytest.raises(ValueError, match=r"q <= min\(g, d, d'\)"):
        MeanMCA(5).fit(x, y, gx, gy4)
    with pytest.raises(ValueError, match="n_components"):
        WeaklyPairedMCA(6).fit(x, y, gx, gy4)
    xn = x.copy()
    xn[3, 2] = np.nan
    with pytest.raises(ValueError, match="X contains NaN"):
        WeaklyPairedMCA(2).fit(xn, y, gx, gy4)
    with pytest.raises(ValueError, match=r"x_groups must have shape \(20,\)"):
        WeaklyPairedMCA(2).fit(x, y, gx[:-1], gy4)
    with pytest.raises(ValueError, match="paired rows"):
        MCA(2).fit(x, y)
    with pytest.raises(ValueError, match="not fitted"):
        MCA(2).transform(x)
    m = MCA(2).fit(x, rng.standard_normal((20, 4)))
    with pytest.raises(ValueError, match=r"X must have shape \(n, 5\)"):
        m.transform(rng.standard_normal((3, 6)))
    with pytest.raises(ValueError, match="pairing"):
        MultiModalMCA(2, pairing="nope").fit([x, x])
    with pytest.raises(ValueError, match="groups only in Y"):
        KernelWeaklyPairedMCA(2).fit(x, y, gx, gy)


def test_multimodal_weak_pairing_recovers_pairings_for_three_modalities():
    rng = np.random.default_rng(10)
    n, k = 300, 4
    z = rng.standard_normal((n, k))
    groups = np.repeat(np.arange(n // 5), 5)
    views, perms = [], []
    for i, d in enumerate((20, 15, 12)):
        basis = np.linalg.qr(rng.standard_normal((d, k)))[0]
        v = z @ basis.T + 0.1 * rng.standard_normal((n, d))
        perm = np.arange(n) if i == 0 else mixed_groups(rng, n, 5)[1]
        views.append(v[perm])
        perms.append(perm)
    mm = MultiModalMCA(n_components=k, pairing="weak").fit(views, [groups] * 3)
    for (i, j), (rows, cols) in mm.pairs_.items():
        # Row r of view i holds latent perms[i][r]; a correct pair holds the same latent.
        assert np.mean(perms[i][rows] == perms[j][cols]) >= 0.9, (i, j)
    for eta in np.unique(mm.eta_trace_):
        t = mm.objective_trace_[mm.eta_trace_ == eta]
        assert np.all(np.diff(t) >= -1e-9 * np.abs(t).max())
    # With two modalities the weak multi-modal fit equals WMCA's pairing and directions.
    x, y = views[0], views[1]
    mm2 = MultiModalMCA(n_components=k, pairing="weak").fit([x, y], [groups, groups])
    w = WeaklyPairedMCA(n_components=k).fit(x, y, groups, groups)
    order = np.argsort(w.x_pairs_)
    rows, cols = mm2.pairs_[0, 1]
    assert_allclose(cols[np.argsort(rows)], w.y_pairs_[order])
    assert_allclose(np.abs(mm2.weights_[0].T @ w.x_weights_), np.eye(k), atol=1e-6)


def test_weakly_paired_variants_share_their_hyper_parameter_checks():
    rng = np.random.default_rng(11)
    x, y = rng.standard_normal((20, 5)), rng.standard_normal((20, 4))
    g = np.repeat(np.arange(4), 5)
    fits = {
        "linear": lambda **kw: WeaklyPairedMCA(2, **kw).fit(x, y, g, g),
        "kernel": lambda **kw: KernelWeaklyPairedMCA(2, **kw).fit(x, y, g, g),
        "multimodal": lambda **kw: MultiModalMCA(2, pairing="weak", **kw).fit([x, y], [g, g]),
    }
    bad = [({"max_iter": 0}, "max_iter must be an integer >= 1"),
           ({"max_iter": 2.5}, "max_iter must be an integer >= 1"),
           ({"tol": -1e-3}, "tol must be a finite number >= 0"),
           ({"tol": np.inf}, "tol must be a finite number >= 0"),
           ({"n_annealing_steps": 0}, "n_annealing_steps must be an integer >= 1")]
    for name, fit in fits.items():
        for kwargs, message in bad:
            with pytest.raises(ValueError, match=message):
                fit(**kwargs)
        est = fit(n_annealing_steps=3, max_iter=4)
        assert est.n_iter_.shape == (3,), name
        assert np.all((est.n_iter_ >= 1) & (est.n_iter_ <= 4)), name
        assert len(est.objective_trace_) == 2 * est.n_iter_.sum() == len(est.eta_trace_), name
    # The kernel WMCA with a linear kernel runs the same alternation as the linear one.
    lw = fits["linear"](n_annealing_steps=3)
    kw = KernelWeaklyPairedMCA(2, kernel="linear", n_annealing_steps=3).fit(x, y, g, g)
    assert_array_equal(kw.n_iter_, lw.n_iter_)
    assert_allclose(kw.objective_trace_, lw.objective_trace_, rtol=1e-8)
