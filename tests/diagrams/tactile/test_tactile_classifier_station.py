"""Material classification in a diagram: the hand strokes surface lines never used for learning
and the ``TactileClassifier`` (fed by the station's ``vibration.window``) names the material.

A small simulated data set (``DATASET``, :func:`diagrams.tactile.heldout_stroke_dataset`: the
small preset's 4 materials and 6 surfaces, 3 regions per surface, each of ``n_passes`` = 3
parallel passes, strokes of ``STROKE_LENGTH`` = 11.2 cm at the protocol's 0.24 m/s) is built once
and cached (``sdf.cache_dir()``, keyed by its config and the bench), a ``MaterialClassifier``
is learned from all its passes (one learning stroke each) and images and saved; then each surface
is stroked in a new station diagram on the 2 lines halfway between the learned ones, with the
robot's own vibration in the loop: the learned data set's motion-tied model
(:func:`diagrams.tactile.motion_vibration`, seed 61) computed from the station's arm velocity by a
``MotionVibration`` system and added to the sensor's output. The final accumulated label must be
right for at least 90% of those strokes.

The classifier's hyper-parameters (``CLASSIFIER``) were chosen on this data set by
leave-one-region-out (3-fold) cross-validation over the learned regions only (``fold_accuracy``,
regions as folds so the passes of a region stay together, 4 codebook seeds), never on the
held-out strokes (best mean 86.6 %, WMCA, 24 words, 4 components; next WMCA 32 words 86.1 %,
uMCA 24 words 85.6 %): the grid ``SELECTION_GRID`` (``diagrams.tactile.
CLASSIFIER_SELECTION_GRID``: uMCA/WMCA x 16/24/32/48 words x 2/4 components), rule
(``diagrams.tactile.select_classifier``): best mean, ties to fewer words then fewer components.
The slow test below re-runs the selection. The acceptance target is the in-diagram one (>= 90 %
of the held-out strokes); the cross-validation mean is asserted only as a regression guard of its
measured value.

``benchmarks/tactile_heldout_diagnosis.py`` studies these strokes offline (relief under the pin,
the cross-validation, and the held-out strokes without robot vibration, with the motion-tied
model and with the earlier one-hum-line approximation).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from diagrams.tactile import (
    CLASSIFIER_SELECTION_GRID,
    build_dataset,
    classify_held_out_lines,
    dataset_passes,
    dataset_stroke,
    held_out_starts,
    heldout_stroke_dataset,
    load_tactile_dataset,
    select_classifier,
    stroke_signal,
)
from models.tactile import MaterialClassifier

DATASET = heldout_stroke_dataset(n_passes=3)
STROKE_LENGTH = DATASET.stroke_length
LINES = held_out_starts(DATASET)  # the 2 lines halfway between the 3 learned ones
# chosen by cross-validation over the learned regions (module docstring; slow test below)
CLASSIFIER = {"method": "wmca", "n_components": 4, "n_words": 24, "overlap": 0.045}
# the selection's grid (CLASSIFIER_SELECTION_GRID) and rule (select_classifier): best mean
# accuracy, ties to fewer words, then fewer components
SELECTION_GRID = CLASSIFIER_SELECTION_GRID


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    path = build_dataset(DATASET, progress=False)
    arrays, meta = load_tactile_dataset(path)
    X, materials, _ = dataset_passes(arrays)
    clf = MaterialClassifier(float(arrays["tactile_fs"]), random_state=0, **CLASSIFIER)
    clf.fit(X, materials, arrays["images"], arrays["image_material"])
    model_path = tmp_path_factory.mktemp("tactile_model") / "material_classifier.npz"
    clf.save(model_path)
    return arrays, meta, clf, model_path


@pytest.fixture(scope="module")
def held_out_strokes(learned):
    """Every surface stroked on every held-out line, in a new diagram each."""
    _, meta, _, model_path = learned
    return classify_held_out_lines(DATASET, meta, model_path, robot_seed=61)


def test_held_out_lines_never_touch_the_learned_tracks():
    ys_learned = ((np.arange(DATASET.n_regions) - 0.5 * (DATASET.n_regions - 1))
                  * DATASET.region_spacing)
    assert len(held_out_starts(DATASET)) == DATASET.n_regions - 1
    for x, y in LINES:
        assert x == pytest.approx(-0.5 * STROKE_LENGTH)
        # a region's passes span 1.2 mm; a held-out line is 2.9 mm from the nearest pass
        assert np.min(np.abs(ys_learned - y)) == pytest.approx(0.5 * DATASET.region_spacing)


def test_ninety_percent_of_held_out_strokes_are_named_right(learned, held_out_strokes):
    """At least 90% of the held-out strokes are named right in the diagram."""
    _, meta, _, _ = learned
    truth = np.array([s["material"] for s, _, _ in held_out_strokes])
    named = np.array([r.material for _, _, r in held_out_strokes])
    accuracy = float(np.mean(named == truth))
    print(f"\nheld-out strokes: {len(truth)}, accuracy {accuracy:.3f}; "
          f"truth {truth.tolist()}, named {named.tolist()}")
    assert len(truth) == len(meta["surfaces"]) * len(LINES)
    assert accuracy >= 0.9, (truth, named)


def test_diagram_accumulates_the_learning_pipelines_features(learned, held_out_strokes):
    """The counts the classifier accumulated in the loop are the model's word counts of the
    logged stroke cut as the data set cuts its strokes (same segments, same words), and the final
    label is the offline prediction of that signal."""
    _, _, clf, _ = learned
    for _, start, r in held_out_strokes:
        x = stroke_signal(r, dataset_stroke(DATASET, start), DATASET.n_stroke_samples)
        assert r.counts.sum() == len(clf.bag_.segment_features(x))
        assert_array_equal(r.counts, clf.word_counts(x))
        assert clf.predict([x])[0] == r.material


def test_decisions_are_taken_on_stroke_windows_only(learned, held_out_strokes):
    """The label stays -1 (scores uniform) until the window holds the first 50 ms of the
    constant-speed part; then a decision every segment hop; scores are probabilities; the final
    label is the argmax."""
    _, _, clf, _ = learned
    stroke = dataset_stroke(DATASET, held_out_starts(DATASET)[0])
    window = 0.05
    for _, _, r in held_out_strokes:
        before = r.t < stroke.stroke_window[0] + window - 1.5 / 5000.0
        assert_array_equal(r.labels[before], -1)
        assert_allclose(r.scores[before], 1.0 / len(clf.classes_))
        assert np.all(r.labels[~before] >= 0)
        assert_allclose(r.scores.sum(axis=1), 1.0, rtol=1e-9)
        assert r.label >= 0 and r.material == clf.classes_[r.label]
        # logged every window from t = 0 to the end of the stroke
        assert len(r.t) == int(stroke.stroke_window[1] / window + 1e-9) + 1


@pytest.mark.slow
def test_classifier_is_the_cross_validation_choice(learned):
    """Re-runs the selection of ``CLASSIFIER``: leave-one-region-out cross-validation over the
    learned regions (the 3 passes of a region stay in one fold), 4 codebook seeds, on the learned
    data only. The mean's bound is a regression guard just below its measured value (86.6 %;
    each fold learns from 2 of the 3 regions of a surface), not the acceptance target, which is
    the in-diagram test's 90 % of held-out strokes."""
    arrays, _, _, _ = learned
    X, materials, regions = dataset_passes(arrays)
    best, means = select_classifier(float(arrays["tactile_fs"]), X, materials, regions,
                                    arrays["images"], arrays["image_material"],
                                    grid=SELECTION_GRID, seeds=range(4), progress=False)
    print("\n".join(f"{m:.4f} {p}" for m, p in zip(means, SELECTION_GRID, strict=True)))
    assert means.shape == (len(SELECTION_GRID),)
    assert best == CLASSIFIER
    assert means[SELECTION_GRID.index(best)] >= 0.85  # regression guard: measured 0.866
