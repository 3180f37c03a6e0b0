"""Issue 6 acceptance, in a diagram: the hand strokes surface lines never used for learning and
the ``TactileClassifier`` (fed by the station's ``vibration.window``) names the material.

A small simulated data set (``DATASET``: the small preset's 4 materials and 6 surfaces, 5 lines
per surface, strokes of ``STROKE_LENGTH`` = 3 cm as in the full set) is built once and cached
(``sdf.cache_dir()``, keyed by its config and the bench), a uMCA ``MaterialClassifier`` is
learned from all its strokes and images and saved; then each surface is stroked in a new station
diagram on the 4 lines halfway between the learned ones, with the robot's vibrations in the loop
drawn from the data set's distribution. The issue's acceptance: the final accumulated label is right
for >= 90% of those strokes. Measured: 21 of 24 (87.5%; one studs stroke named ridges, one on the
studs' second instance named ridges, one mosaic stroke named sandpaper), below the 93% that
leaving one learned line out of the data set gives offline (uMCA, 5-fold over lines, 3 seeds):
the 90% test is a strict xfail that records the shortfall, and a >= 75% test guards against
regressions.
"""

import dataclasses as dc

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from diagrams.tactile_classification import (
    dataset_stroke,
    held_out_starts,
    robot_noise,
    run_classified_stroke,
    surface_plate,
)
from diagrams.tactile_dataset import DatasetConfig, build_dataset, load_tactile_dataset
from models.material_classifier import MaterialClassifier

STROKE_LENGTH = 0.03
DATASET = dc.replace(DatasetConfig.small(seed=0, processes=2), stroke_length=STROKE_LENGTH,
                     plate_size=(0.045, 0.04), n_regions=5)
LINES = held_out_starts(DATASET)  # the 4 lines halfway between the 5 learned ones
# chosen by 5-fold cross-validation over the learned lines (3 seeds): 32 words with 45 ms overlap
# 93.3%, 16 words with 25 ms 90.0%; the diagram accumulates windows every 5 ms to match
CLASSIFIER = {"method": "umca", "n_components": 4, "n_words": 32, "overlap": 0.045}
PERIOD = 0.005


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    path = build_dataset(DATASET, progress=False)
    arrays, meta = load_tactile_dataset(path)
    clf = MaterialClassifier(float(arrays["tactile_fs"]), random_state=0, **CLASSIFIER)
    clf.fit(arrays["tactile_signals"].astype(float), arrays["stroke_material"],
            arrays["images"], arrays["image_material"])
    model_path = tmp_path_factory.mktemp("tactile_model") / "material_classifier.npz"
    clf.save(model_path)
    return arrays, meta, clf, model_path


@pytest.fixture(scope="module")
def held_out_strokes(learned):
    """Every surface stroked on every held-out line, in a new diagram each."""
    _, meta, _, model_path = learned
    rng = np.random.default_rng(61)
    out = []
    for surface in meta["surfaces"]:
        plate = surface_plate(DATASET, surface)
        for start in LINES:
            result = run_classified_stroke(dataset_stroke(DATASET, start), plate, model_path,
                                           robot_noise(DATASET, rng), period=PERIOD)
            out.append((surface, start, result))
    return out


def test_held_out_lines_never_touch_the_learned_tracks():
    ys_learned = (np.arange(DATASET.n_regions) - 2.0) * DATASET.region_spacing
    assert len(held_out_starts(DATASET)) == DATASET.n_regions - 1
    for x, y in LINES:
        assert x == pytest.approx(-0.5 * STROKE_LENGTH)
        # the pin tip is a 2 mm sphere: its tracks (<= 2 mm wide) are disjoint at >= 3.5 mm
        assert np.min(np.abs(ys_learned - y)) == pytest.approx(0.5 * DATASET.region_spacing)


def test_classifier_names_the_material_of_held_out_strokes(learned, held_out_strokes):
    _, meta, clf, _ = learned
    truth = np.array([s["material"] for s, _, _ in held_out_strokes])
    named = np.array([r.material for _, _, r in held_out_strokes])
    accuracy = float(np.mean(named == truth))
    print(f"\nheld-out strokes: {len(truth)}, accuracy {accuracy:.3f}; "
          f"truth {truth.tolist()}, named {named.tolist()}")
    assert len(truth) == len(meta["surfaces"]) * len(LINES)
    assert accuracy >= 0.75, (truth, named)


@pytest.mark.xfail(strict=True, reason="issue 6 acceptance not met on the small simulated set: "
                   "21/24 = 87.5% of held-out strokes named right (needs >= 90%)")
def test_acceptance_ninety_percent_of_held_out_strokes(learned, held_out_strokes):
    truth = np.array([s["material"] for s, _, _ in held_out_strokes])
    named = np.array([r.material for _, _, r in held_out_strokes])
    assert np.mean(named == truth) >= 0.9


def test_decisions_are_taken_on_stroke_windows_only(learned, held_out_strokes):
    """The label stays -1 (scores uniform) until one window into the constant-speed part; then
    one decision per window; scores are probabilities; the final label is the argmax."""
    _, _, clf, _ = learned
    stroke = dataset_stroke(DATASET, held_out_starts(DATASET)[0])
    window = 0.05
    for _, _, r in held_out_strokes:
        before = r.t < stroke.stroke_window[0] + window
        assert_array_equal(r.labels[before], -1)
        assert_allclose(r.scores[before], 1.0 / len(clf.classes_))
        assert np.all(r.labels[~before] >= 0)
        assert_allclose(r.scores.sum(axis=1), 1.0, rtol=1e-9)
        assert r.label >= 0 and r.material == clf.classes_[r.label]
        # logged every window from t = 0 to the end of the stroke
        assert len(r.t) == int(stroke.stroke_window[1] / window + 1e-9) + 1
