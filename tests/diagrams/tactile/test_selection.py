"""``diagrams.tactile.select_classifier``: the grid, the rule and the checks of its input."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from diagrams.tactile import CLASSIFIER_SELECTION_GRID, select_classifier
from models.tactile import fold_accuracy, make_materials_dataset


@pytest.fixture(scope="module")
def small():
    ds = make_materials_dataset(n_materials=3, n_surfaces=3, n_regions=3, n_images=2,
                                duration=0.5, image_shape=(96, 96), n_similar=0,
                                random_state=3)
    return ds


def test_default_grid_is_umca_and_wmca_over_words_and_components():
    assert len(CLASSIFIER_SELECTION_GRID) == 16
    assert {p["method"] for p in CLASSIFIER_SELECTION_GRID} == {"umca", "wmca"}
    assert sorted({p["n_words"] for p in CLASSIFIER_SELECTION_GRID}) == [16, 24, 32, 48]
    assert sorted({p["n_components"] for p in CLASSIFIER_SELECTION_GRID}) == [2, 4]


def test_the_best_mean_wins_and_equals_fold_accuracy(small):
    fs = float(small["tactile_fs"])
    grid = [{"method": "umca", "n_components": 2, "n_words": w, "overlap": 0.0125}
            for w in (4, 12)]
    args = (small["tactile_signals"], small["stroke_material"], small["stroke_region"],
            small["images"], small["image_material"])
    best, means = select_classifier(fs, *args, grid=grid, seeds=[0, 1], progress=False)
    expected = [fold_accuracy(fs, p, *args[:3], *args[3:], seeds=[0, 1]).mean() for p in grid]
    assert_allclose(means, expected)
    top = max(means)
    # the best mean; among equal means the fewer words (grid order puts 4 words first)
    assert best == grid[int(np.flatnonzero(np.round(means, 6) == round(top, 6))[0])]


def test_ties_go_to_fewer_words_then_fewer_components(small):
    fs = float(small["tactile_fs"])
    same = {"method": "umca", "n_components": 2, "n_words": 8, "overlap": 0.0125}
    grid = [dict(same, n_words=8, n_components=2), dict(same, n_words=4, n_components=2),
            dict(same, n_words=4, n_components=1)]
    # the same setting twice scores the same: the earlier one is chosen
    tied = [dict(same), dict(same)]
    best, means = select_classifier(fs, small["tactile_signals"], small["stroke_material"],
                                    small["stroke_region"], small["images"],
                                    small["image_material"], grid=tied, seeds=[0],
                                    progress=False)
    assert means[0] == means[1] and best == tied[0]
    best, means = select_classifier(fs, small["tactile_signals"], small["stroke_material"],
                                    small["stroke_region"], small["images"],
                                    small["image_material"], grid=grid, seeds=[0],
                                    progress=False)
    order = sorted(range(3), key=lambda i: (-round(means[i], 6), grid[i]["n_words"],
                                            grid[i]["n_components"], i))
    assert best == grid[order[0]]


@pytest.mark.parametrize("kwargs, match", [
    ({"grid": []}, "grid must hold"),
    ({"grid": [{"method": "umca"}]}, "n_words and n_components"),
    ({"seeds": []}, "seeds must hold"),
])
def test_bad_input_names_the_argument(small, kwargs, match):
    with pytest.raises(ValueError, match=match):
        select_classifier(float(small["tactile_fs"]), small["tactile_signals"],
                          small["stroke_material"], small["stroke_region"], progress=False,
                          **kwargs)
