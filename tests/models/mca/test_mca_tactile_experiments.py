"""The protocol of the thesis' tactile experiments (6.4.3) on small seeded feature sets."""

from __future__ import annotations

import numpy as np
from numpy.testing import assert_allclose, assert_array_equal

from models.tactile import evaluate_split, make_split, paired_drop, split_rng


def _features(n_materials: int = 6, seed: int = 0) -> dict:
    """Features shaped like the thesis': 5 strokes / 4 images of 8 strips per surface; some
    materials have two surfaces; X carries the material in 3 dimensions, Y in 2."""
    rng = np.random.default_rng(seed)
    surfaces = np.r_[np.arange(n_materials), np.arange(n_materials // 2)]
    sm = np.repeat(surfaces, 5)
    image_material = np.repeat(surfaces, 4)
    strip_image = np.repeat(np.arange(len(image_material)), 8)
    strip_material = image_material[strip_image]
    cx, cy = rng.normal(size=(n_materials, 3)), rng.normal(size=(n_materials, 2))
    X = np.hstack([cx[sm], np.zeros((len(sm), 9))]) + 0.3 * rng.normal(size=(len(sm), 12))
    Y = np.hstack([cy[strip_material], np.zeros((len(strip_material), 6))]) \
        + 0.3 * rng.normal(size=(len(strip_material), 8))
    return {"X": X, "Y": Y, "stroke_material": sm, "strip_image": strip_image,
            "strip_material": strip_material}


def test_experiment_3_reuses_experiment_1_halves_and_mixes_every_group():
    F = _features()
    n_mat = len(np.unique(F["stroke_material"]))
    for r in range(5):
        s1 = make_split(1, F, split_rng(1, 7, r))
        s3 = make_split(3, F, split_rng(3, 7, r))
        # the same learning samples and the same testing strokes ("the same as in experiment 1")
        assert_array_equal(s1["x_idx"], s3["x_idx"])
        assert_array_equal(s1["y_idx"], s3["y_idx"])
        assert_array_equal(s1["test_idx"], s3["test_idx"])
        assert np.intersect1d(s1["x_idx"], s1["test_idx"]).size == 0
        # experiment 1: groups are the materials; every material has learning and test strokes
        assert_array_equal(s1["gx"], F["stroke_material"][s1["x_idx"]])
        assert_array_equal(s1["gy"], F["strip_material"][s1["y_idx"]])
        assert set(F["stroke_material"][s1["test_idx"]]) == set(range(n_mat))
        # experiment 3: g balanced groups in both modalities, each mixing materials
        for g, idx, mat in ((s3["gx"], s3["x_idx"], F["stroke_material"]),
                            (s3["gy"], s3["y_idx"], F["strip_material"])):
            counts = np.bincount(g, minlength=n_mat)
            assert counts.size == n_mat and counts.max() - counts.min() <= 1
            mixed = [len(np.unique(mat[idx][g == h])) for h in range(n_mat)]
            assert np.mean(np.array(mixed) > 1) > 0.5
        # half of each material's strokes learned (5 strokes: 2 or 3; 10 strokes: 5)
        per_mat = np.bincount(F["stroke_material"][s1["x_idx"]], minlength=n_mat)
        assert np.all((per_mat >= 2) & (per_mat <= 5))
    # another seed gives other halves
    other = make_split(1, F, split_rng(1, 8, 0))
    first = make_split(1, F, split_rng(1, 7, 0))
    assert not np.array_equal(other["x_idx"], first["x_idx"])


def test_experiment_2_learns_ten_materials_and_tests_the_others():
    F = _features(n_materials=12)
    s2 = make_split(2, F, split_rng(2, 0, 0))
    learned = np.unique(F["stroke_material"][s2["x_idx"]])
    tested = np.unique(F["stroke_material"][s2["test_idx"]])
    assert len(learned) == 10 and len(tested) == 2
    assert np.intersect1d(learned, tested).size == 0
    assert_array_equal(np.unique(F["strip_material"][s2["y_idx"]]), learned)


def test_wmca_pairing_diagnostic_and_paired_difference():
    F = _features()
    qs = [1, 2, 3]
    s1 = make_split(1, F, split_rng(1, 0, 0))
    s3 = make_split(3, F, split_rng(3, 0, 0))
    o1 = evaluate_split(F, s1, qs, np.random.default_rng(0), ("pca", "wmca"), True, 6)
    o3 = evaluate_split(F, s3, qs, np.random.default_rng(0), ("pca", "wmca"), False, 6)
    # groups = materials: every inferred pair joins one material
    assert_allclose(o1["wmca"]["pairing"], 1.0)
    assert_allclose(o1["wmca"]["pairing_chance"], 1.0)
    # mixed groups: the random-strip rate is about 1 / n_materials
    assert 0.05 < o3["wmca"]["pairing_chance"] < 0.4
    assert all(0.0 <= p <= 1.0 for p in o3["wmca"]["pairing"])
    assert len(o1["wmca"]["entropy"]) == len(qs) and o3["wmca"]["entropy"] == []
    # paired difference from per-repetition accuracies
    a1 = np.array([[0.5, 0.6], [0.4, 0.7], [0.5, 0.5]])
    a3 = np.array([[0.6, 0.4], [0.5, 0.5], [0.4, 0.5]])
    res = {"experiment_1": {"qs": [1, 2], "methods": {"wmca": {"_accuracy_runs": a1}}},
           "experiment_3": {"qs": [1, 2], "methods": {"wmca": {"_accuracy_runs": a3}}}}
    d = paired_drop(res)["wmca"]
    assert d["q_exp1"] == 2 and d["q_exp3"] == 1 and d["repetitions"] == 3
    diff = a3[:, 0] - a1[:, 1]
    assert_allclose(d["best_q"]["mean"], diff.mean())
    assert_allclose(d["best_q"]["sem"], diff.std(ddof=1) / np.sqrt(3))
    assert_allclose(d["at_exp1_q"]["mean"], (a3[:, 1] - a1[:, 1]).mean())
