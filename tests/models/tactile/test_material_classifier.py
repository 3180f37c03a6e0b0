"""Material classification pipeline, evaluation functions and the experiment script (small)."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.tactile import (
    DATASET_LAYOUT,
    MaterialClassifier,
    conditional_entropy,
    fold_accuracy,
    kmeans_labels,
    loo_nn_accuracy,
    make_materials_dataset,
    pca_weights,
)

ROOT = Path(__file__).resolve().parents[3]


def test_conditional_entropy_values():
    assert conditional_entropy(np.array([0, 0, 1, 1]), np.array([5, 5, 7, 7])) == 0.0
    # One cluster holding two equally likely labels: 1 bit.
    assert_allclose(conditional_entropy(np.array([0, 1, 0, 1]), np.zeros(4)), 1.0)
    # Half the data pure, half a 50/50 mix: 0.5 bit; in nats 0.5 ln 2.
    lt, cl = np.array([0, 0, 1, 2]), np.array([0, 0, 1, 1])
    assert_allclose(conditional_entropy(lt, cl), 0.5)
    assert_allclose(conditional_entropy(lt, cl, base=np.e), 0.5 * np.log(2))
    with pytest.raises(ValueError, match="equal length"):
        conditional_entropy(lt, cl[:3])


def test_loo_accuracy_kmeans_and_pca():
    rng = np.random.default_rng(0)
    centres = rng.normal(0, 10, (4, 3))
    labels = np.repeat(np.arange(4), 10)
    Z = centres[labels] + rng.normal(0, 0.5, (40, 3))
    assert loo_nn_accuracy(Z, labels) == 1.0
    assert loo_nn_accuracy(Z, rng.permutation(labels)) < 0.5
    clusters = kmeans_labels(Z, 4, random_state=0)
    assert conditional_entropy(labels, clusters) == 0.0
    mean, w = pca_weights(Z, 2)
    assert_allclose(w.T @ w, np.eye(2), atol=1e-12)
    assert_allclose(mean, Z.mean(0))
    with pytest.raises(ValueError, match="labels must have shape"):
        loo_nn_accuracy(Z, labels[:5])


@pytest.fixture(scope="module")
def small_set():
    return make_materials_dataset(n_materials=5, n_surfaces=6, n_regions=6, n_similar=0,
                                  hum_level=0.5, duration=1.5, image_shape=(96, 96),
                                  random_state=3)


def test_synthetic_dataset_layout(small_set):
    ds = small_set
    assert set(DATASET_LAYOUT) == set(ds)
    assert ds["tactile_signals"].shape == (36, 7500)
    assert ds["images"].shape == (24, 96, 96) and ds["images"].dtype == np.uint8
    assert_array_equal(np.bincount(ds["stroke_material"]), [12, 6, 6, 6, 6])
    assert_array_equal(ds["image_material"], np.repeat([0, 1, 2, 3, 4, 0], 4))
    again = make_materials_dataset(n_materials=5, n_surfaces=6, n_regions=6, n_similar=0,
                                   hum_level=0.5, duration=1.5, image_shape=(96, 96),
                                   random_state=3)
    assert_array_equal(again["tactile_signals"], ds["tactile_signals"])


def test_classifier_pipeline_predicts_unseen_regions_and_round_trips(small_set, tmp_path):
    ds = small_set
    learn = ds["stroke_region"] < 4
    accs = {}
    for method in ("naive", "pca", "umca", "wmca"):
        clf = MaterialClassifier(fs=5000.0, method=method, n_components=4, n_words=48,
                                 random_state=0)
        clf.fit(ds["tactile_signals"][learn], ds["stroke_material"][learn], ds["images"],
                ds["image_material"])
        pred = clf.predict(ds["tactile_signals"][~learn])
        accs[method] = np.mean(pred == ds["stroke_material"][~learn])
        scores = clf.predict_scores(ds["tactile_signals"][~learn])
        assert_allclose(scores.sum(1), 1.0)
        assert_array_equal(clf.classes_[scores.argmax(1)], pred)
    assert accs["umca"] >= 0.8, accs
    clf.save(tmp_path / "clf.npz")
    back = MaterialClassifier.load(tmp_path / "clf.npz")
    assert_allclose(back.predict_scores(ds["tactile_signals"][:3]),
                    clf.predict_scores(ds["tactile_signals"][:3]))
    with pytest.raises(ValueError, match="needs images"):
        MaterialClassifier(fs=5000.0, method="umca", n_words=8).fit(
            ds["tactile_signals"][:10], ds["stroke_material"][:10])
    with pytest.raises(ValueError, match="method must be one of"):
        MaterialClassifier(fs=5000.0, method="lda").fit(ds["tactile_signals"][:2], [0, 1])


def test_fold_accuracy_is_leave_one_fold_out(small_set):
    """Each fold predicted by a pipeline learned without it, per seed; bad folds raise."""
    ds = small_set
    keep = ds["stroke_region"] < 3
    X, y, f = ds["tactile_signals"][keep], ds["stroke_material"][keep], ds["stroke_region"][keep]
    params = {"method": "pca", "n_components": 3, "n_words": 16}
    accs = fold_accuracy(5000.0, params, X, y, f, seeds=(0, 4))
    for acc, seed in zip(accs, (0, 4), strict=True):
        right = 0
        for r in range(3):
            clf = MaterialClassifier(5000.0, random_state=seed, **params).fit(X[f != r], y[f != r])
            right += np.sum(clf.predict(X[f == r]) == y[f == r])
        assert acc == right / len(y)
    assert accs.shape == (2,) and np.all((accs > 0.5) & (accs <= 1.0)), accs
    with pytest.raises(ValueError, match="at least two distinct values"):
        fold_accuracy(5000.0, params, X, y, np.zeros(len(y)))
    with pytest.raises(ValueError, match="folds must have shape"):
        fold_accuracy(5000.0, params, X, y, f[:-1])


def _run_experiments_script(out_dir: Path, *args: str) -> dict:
    """``benchmarks/tactile_experiments.py`` in a subprocess writing to ``out_dir``; its JSON."""
    name = args[args.index("--name") + 1]
    subprocess.run([sys.executable, "benchmarks/tactile_experiments.py", *args,
                    "--output-dir", str(out_dir)], cwd=ROOT, check=True, capture_output=True)
    return json.loads((out_dir / f"{name}.json").read_text())


def test_experiment_script_runs_small(tmp_path):
    res = _run_experiments_script(tmp_path, "--small", "--quick", "--repetitions", "2",
                                  "--q-max", "6", "--n-words", "32", "--speed-repeats", "2",
                                  "--name", "small")
    assert res["synthetic"]
    for exp in (1, 2, 3):
        r = res[f"experiment_{exp}"]
        assert set(r["methods"]) == {"naive", "pca", "umca", "wmca", "cca"}
        acc = np.array(r["methods"]["umca"]["accuracy"]["mean"])
        assert acc.shape == (len(r["qs"]),) and np.all((acc >= 0) & (acc <= 1))
    assert "entropy" in res["experiment_1"]["methods"]["wmca"]
    md = (tmp_path / "small.md").read_text()
    assert "SYNTHETIC" in md and "95.15" in md
    assert (tmp_path / "small.png").exists() and (tmp_path / "small.json").exists()


@pytest.mark.slow
def test_experiments_on_full_synthetic_set_reproduce_the_thesis_ordering(tmp_path):
    """Experiment 1: uMCA and WMCA beat PCA, which beats naive, on accuracy and entropy;
    experiment 3: uMCA loses more than WMCA when groups are mixed (thesis 6.4.4)."""
    res = _run_experiments_script(tmp_path, "--quick", "--repetitions", "8", "--name", "slow",
                                  "--speed-repeats", "5")
    e1, e3 = res["experiment_1"]["methods"], res["experiment_3"]["methods"]

    def best(entry, key, fn):
        return fn(entry[key]["mean"])

    acc = {m: best(e, "accuracy", max) for m, e in e1.items()}
    ent = {m: best(e, "entropy", min) for m, e in e1.items()}
    assert acc["umca"] > acc["pca"] > acc["naive"], acc
    assert acc["wmca"] > acc["pca"], acc
    assert ent["umca"] < ent["pca"] < ent["naive"], ent
    drop = {m: acc[m] - best(e3[m], "accuracy", max) for m in ("umca", "wmca")}
    assert drop["umca"] > drop["wmca"], drop
    assert res["speed"]["wmca_q16_ms_median"] < 100.0
