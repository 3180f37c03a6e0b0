import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.stats import multivariate_normal

from models.contact_kernel import (
    KERNEL_KINDS,
    ContactDistribution,
    contact_gram,
    contact_gram_from_vectors,
    contact_kernel,
    distribution_vector,
    weighted_moments,
)


def random_spd(rng, n, scale=1e-4):
    A = rng.normal(size=(n, 3, 3)) * np.sqrt(scale)
    return A @ np.swapaxes(A, 1, 2) + 1e-6 * np.eye(3)


def random_set(rng, n):
    return rng.normal(scale=0.02, size=(n, 3)), random_spd(rng, n)


# ------------------------------------------------------------------ moments
def test_weighted_moments_match_numpy_cov(rng):
    pts = rng.normal(size=(40, 3))
    w = rng.uniform(0.1, 2.0, size=40)
    mean, cov = weighted_moments(pts, w)
    assert_allclose(mean, np.average(pts, axis=0, weights=w))
    assert_allclose(cov, np.cov(pts.T, aweights=w, bias=True), rtol=1e-12, atol=1e-14)


def test_weighted_moments_of_square_grid():
    # Uniform weights on a 0.1 m x 0.1 m grid of 11 x 11 points: variance (n^2-1)/12 * h^2
    g = np.linspace(-0.05, 0.05, 11)
    x, y = np.meshgrid(g, g)
    pts = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 0.3)])
    mean, cov = weighted_moments(pts, np.ones(len(pts)))
    assert_allclose(mean, [0, 0, 0.3], atol=1e-15)
    var = (11**2 - 1) / 12 * 0.01**2
    assert_allclose(cov, np.diag([var, var, 0.0]), atol=1e-15)


def test_weighted_moments_bad_input():
    with pytest.raises(ValueError, match="points"):
        weighted_moments(np.zeros((4, 2)), np.ones(4))
    with pytest.raises(ValueError, match="weights"):
        weighted_moments(np.zeros((4, 3)), np.ones(3))
    with pytest.raises(ValueError, match=">= 0"):
        weighted_moments(np.zeros((2, 3)), [1.0, -1.0])
    with pytest.raises(ValueError, match="positive sum"):
        weighted_moments(np.zeros((2, 3)), [0.0, 0.0])


def test_distribution_vector_empty_and_zero_weight():
    assert_allclose(distribution_vector(np.zeros((0, 3)), np.zeros(0), 0.0, 0.0), np.zeros(15))
    v = distribution_vector(np.array([[0.0, 0, 0], [0.02, 0, 0]]), np.zeros(2), 0.0, 1e-4)
    assert v[0] == 1.0
    assert_allclose(v[3:6], [0.01, 0, 0])
    assert_allclose(v[6], 1e-4)
    assert np.all(np.isfinite(v))


def test_dataclass_roundtrip(rng):
    v = np.concatenate([[1.0, 3.5, 2e-4], rng.normal(size=3), random_spd(rng, 1)[0].ravel()])
    d = ContactDistribution.from_vector(v)
    assert d.active and d.normal_force == 3.5 and d.area == 2e-4
    assert_allclose(d.to_vector(), v)
    assert_allclose(ContactDistribution().to_vector(), np.zeros(15))
    with pytest.raises(ValueError, match=r"v must have shape \(15\)"):
        ContactDistribution.from_vector(np.zeros(14))


# ------------------------------------------------------------------ kernels
def test_known_closed_form_values():
    s = 1e-4
    d = 0.01
    m = np.array([[0.0, 0, 0], [d, 0, 0]])
    c = np.zeros((2, 3, 3))
    el = contact_gram(m, c, kind="expected_likelihood", reg_cov=s)
    assert_allclose(el[0, 1], (2 * np.pi * 2 * s) ** -1.5 * np.exp(-(d**2) / (4 * s)), rtol=1e-12)
    nel = contact_gram(m, c, kind="normalized", reg_cov=s)
    assert_allclose(nel[0, 1], np.exp(-(d**2) / (4 * s)), rtol=1e-12)
    bh = contact_gram(m, c, kind="bhattacharyya", reg_cov=s)
    assert_allclose(bh[0, 1], np.exp(-(d**2) / (8 * s)), rtol=1e-12)
    # Bhattacharyya between concentric Gaussians of variances a and b (per axis):
    # BC = (2 sqrt(ab) / (a + b))^(3/2)
    a, b = 1e-4 + s, 4e-4 + s
    c2 = np.stack([np.eye(3) * 1e-4, np.eye(3) * 4e-4])
    bh2 = contact_gram(np.zeros((2, 3)), c2, kind="bhattacharyya", reg_cov=s)
    assert_allclose(bh2[0, 1], (2 * np.sqrt(a * b) / (a + b)) ** 1.5, rtol=1e-12)


def test_expected_likelihood_matches_scipy(rng):
    m1, c1 = random_set(rng, 5)
    m2, c2 = random_set(rng, 4)
    S0 = np.diag([1e-5, 2e-5, 3e-5])
    K = contact_gram(m1, c1, m2, c2, kind="expected_likelihood", reg_cov=np.diag(S0))
    ref = np.array(
        [[multivariate_normal(m2[j], c1[i] + c2[j] + 2 * S0).pdf(m1[i]) for j in range(4)]
         for i in range(5)]
    )
    assert_allclose(K, ref, rtol=1e-9)


def test_expected_likelihood_is_an_overlap_integral(rng):
    # Monte-Carlo check of int N(x; m1, S1+S0) N(x; m2, S2+S0) dx against the closed form
    m1, c1 = random_set(rng, 1)
    m2 = m1 + 0.005
    c2 = random_spd(rng, 1)
    s0 = 2e-5
    k = contact_gram(m1, c1, m2, c2, kind="expected_likelihood", reg_cov=s0)[0, 0]
    x = rng.multivariate_normal(m1[0], c1[0] + s0 * np.eye(3), size=400_000)
    mc = multivariate_normal(m2[0], c2[0] + s0 * np.eye(3)).pdf(x).mean()
    assert_allclose(k, mc, rtol=0.02)


@pytest.mark.parametrize("kind", KERNEL_KINDS)
def test_gram_symmetric_psd_and_max_on_diagonal(rng, kind):
    m, c = random_set(rng, 30)
    active = rng.uniform(size=30) > 0.3
    K = contact_gram(m, c, active=active, kind=kind)
    assert K.shape == (30, 30)
    assert_allclose(K, K.T, rtol=1e-12, atol=0)
    eig = np.linalg.eigvalsh(K)
    assert eig.min() > -1e-9 * eig.max()
    if kind != "expected_likelihood":
        assert_allclose(np.diag(K), 1.0)
        assert np.all(K <= 1.0)
        # identical distributions give the maximum
        both = np.outer(active, active) & ~np.eye(30, dtype=bool)
        assert K[both].max() < 1.0
    # empty vs active is 0, empty vs empty is the constant
    assert np.all(K[np.ix_(active, ~active)] == 0.0)
    empty_block = K[np.ix_(~active, ~active)]
    assert_allclose(empty_block, empty_block[0, 0])
    assert empty_block[0, 0] > 0


def test_expected_likelihood_self_similarity_is_max_for_same_cov(rng):
    m, c = random_set(rng, 1)
    s0 = 1e-5
    k_same = contact_gram(m, c, m, c, kind="expected_likelihood", reg_cov=s0)[0, 0]
    for shift in (0.001, 0.01):
        k_shift = contact_gram(m, c, m + shift, c, kind="expected_likelihood", reg_cov=s0)[0, 0]
        assert k_shift < k_same


def test_kernel_decreases_with_distance_and_reg_cov_widens():
    m0 = np.zeros((1, 3))
    c0 = np.zeros((1, 3, 3))
    values = [
        contact_gram(m0, c0, m0 + [[d, 0, 0]], c0, kind="bhattacharyya", reg_cov=1e-4)[0, 0]
        for d in (0.0, 0.005, 0.01, 0.02)
    ]
    assert np.all(np.diff(values) < 0)
    narrow = contact_gram(m0, c0, m0 + 0.01, c0, reg_cov=1e-5)[0, 0]
    wide = contact_gram(m0, c0, m0 + 0.01, c0, reg_cov=1e-3)[0, 0]
    assert narrow < wide


def test_contact_kernel_scalar_and_vectors(rng):
    v1 = np.concatenate([[1.0, 2.0, 1e-4], [0.01, 0, 0], (np.eye(3) * 1e-5).ravel()])
    v2 = np.concatenate([[1.0, 5.0, 3e-4], [0.0, 0, 0], (np.eye(3) * 2e-5).ravel()])
    empty = np.zeros(15)
    d1 = ContactDistribution.from_vector(v1)
    k = contact_kernel(d1, v2, kind="bhattacharyya")
    assert 0 < k < 1
    assert_allclose(k, contact_kernel(v2, d1, kind="bhattacharyya"), rtol=1e-12)
    assert contact_kernel(empty, empty) == 1.0
    assert contact_kernel(empty, v1) == 0.0
    assert contact_kernel(v1, v1) == pytest.approx(1.0)
    V = np.stack([v1, v2, empty])
    K = contact_gram_from_vectors(V)
    assert_allclose(K[0, 1], contact_kernel(v1, v2))
    assert_allclose(contact_gram_from_vectors(V, V[:2]), K[:, :2])


def test_bad_input_messages(rng):
    m, c = random_set(rng, 3)
    with pytest.raises(ValueError, match=r"means must have shape \(n, 3\)"):
        contact_gram(m[:, :2], c)
    with pytest.raises(ValueError, match=r"covs must have shape \(3, 3, 3\)"):
        contact_gram(m, c[:2])
    with pytest.raises(ValueError, match="covs2"):
        contact_gram(m, c, m, c[:, :2])
    with pytest.raises(ValueError, match="kind"):
        contact_gram(m, c, kind="rbf")
    with pytest.raises(ValueError, match="reg_cov"):
        contact_gram(m, c, reg_cov=-1.0)
    with pytest.raises(ValueError, match="reg_cov"):
        contact_gram(m, c, reg_cov=np.ones((2, 2)))
    with pytest.raises(ValueError, match="means2 and covs2"):
        contact_gram(m, c, m)
    with pytest.raises(ValueError, match="active"):
        contact_gram(m, c, active=[True])
    with pytest.raises(ValueError, match="d1"):
        contact_kernel(np.zeros(3), np.zeros(15))
    with pytest.raises(ValueError, match="NaN"):
        contact_gram(np.full((3, 3), np.nan), c)
