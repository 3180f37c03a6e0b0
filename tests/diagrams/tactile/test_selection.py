"""``diagrams.tactile.select_classifier``: the grid, the rule and the checks of its input."""

import concurrent.futures as cf

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from diagrams.tactile import CLASSIFIER_SELECTION_GRID, select_classifier
from diagrams.tactile._selection import _choose_setting
from models.tactile import fold_accuracy, make_materials_dataset

GRID = [{"method": "umca", "n_components": 2, "n_words": w, "overlap": 0.0125} for w in (4, 12)]


@pytest.fixture(scope="module")
def small():
    ds = make_materials_dataset(n_materials=3, n_surfaces=3, n_regions=3, n_images=2,
                                duration=0.5, image_shape=(96, 96), n_similar=0,
                                random_state=3)
    return ds


def _args(ds):
    return (float(ds["tactile_fs"]), ds["tactile_signals"], ds["stroke_material"],
            ds["stroke_region"], ds["images"], ds["image_material"])


@pytest.fixture(scope="module")
def serial_run(small):
    """``(best, means)`` of the serial selection over ``GRID`` with seeds 0 and 1."""
    return select_classifier(*_args(small), grid=GRID, seeds=[0, 1], progress=False)


def _setting(words, components):
    return {"method": "umca", "n_components": components, "n_words": words, "overlap": 0.0125}


def test_default_grid_is_umca_and_wmca_over_words_and_components():
    assert len(CLASSIFIER_SELECTION_GRID) == 16
    assert {p["method"] for p in CLASSIFIER_SELECTION_GRID} == {"umca", "wmca"}
    assert sorted({p["n_words"] for p in CLASSIFIER_SELECTION_GRID}) == [16, 24, 32, 48]
    assert sorted({p["n_components"] for p in CLASSIFIER_SELECTION_GRID}) == [2, 4]


def test_means_equal_fold_accuracy_and_the_rule_picks_the_best(small, serial_run):
    best, means = serial_run
    fs, signals, materials, regions, images, image_material = _args(small)
    expected = [fold_accuracy(fs, p, signals, materials, regions, images, image_material,
                              seeds=[0, 1]).mean() for p in GRID]
    assert_allclose(means, expected)
    assert best == GRID[_choose_setting(GRID, means)]
    assert best is not GRID[_choose_setting(GRID, means)]  # a copy


def test_a_thread_pool_gives_the_serial_result(small, serial_run):
    best, means = serial_run
    with cf.ThreadPoolExecutor(2) as pool:
        best_t, means_t = select_classifier(*_args(small), grid=GRID, seeds=[0, 1],
                                            executor=pool, progress=False)
    assert_array_equal(means_t, means)
    assert best_t == best


def test_equal_means_go_to_fewer_words_then_fewer_components():
    grid = [_setting(8, 2), _setting(4, 2), _setting(4, 1)]
    assert _choose_setting(grid, [0.5, 0.5, 0.5]) == 2
    assert _choose_setting(grid, [0.5, 0.5, 0.4]) == 1


def test_means_equal_to_6_decimals_tie_and_then_the_earlier_setting_wins():
    grid = [_setting(4, 2), _setting(8, 2), _setting(4, 2)]
    # 0.5000001 rounds to 0.5: a tie with setting 2, which has fewer words
    assert _choose_setting(grid, [0.4, 0.5000001, 0.5]) == 2
    # the same setting twice with the same mean: the earlier one
    assert _choose_setting(grid, [0.5, 0.4, 0.5]) == 0


def test_a_strictly_best_mean_wins_regardless_of_words_and_components():
    grid = [_setting(4, 1), _setting(48, 4), _setting(8, 2)]
    assert _choose_setting(grid, [0.5, 0.50001, 0.5]) == 1
    assert _choose_setting(grid, [0.1, 0.2, 0.9]) == 2


def test_choose_setting_needs_one_mean_per_setting():
    with pytest.raises(ValueError, match="one value per setting"):
        _choose_setting([_setting(4, 1)], [0.5, 0.6])
    with pytest.raises(ValueError, match="one value per setting"):
        _choose_setting([], [])


@pytest.mark.parametrize("name, bad, match", [
    ("grid", [], "grid must hold"),
    ("grid", [{"method": "umca"}], "n_words and n_components"),
    ("grid", [_setting(0, 2)], r"grid\[0\]\['n_words'\] must be >= 1"),
    ("grid", [_setting(4, 2), _setting(4, 2.5)], r"grid\[1\]\['n_components'\] must be an integer"),
    ("seeds", [], "seeds must hold"),
    ("seeds", [0, 1.5], r"seeds\[1\] must be an integer"),
    ("seeds", [-1], r"seeds\[0\] must be >= 0"),
    ("fs", 0.0, "fs must be > 0"),
    ("fs", np.inf, "fs must be finite"),
    ("signals", lambda ds: ds["tactile_signals"][0], "signals must have 2 dimension"),
    ("signals", lambda ds: ds["tactile_signals"][:1], "signals needs at least 2 rows"),
    ("materials", lambda ds: ds["stroke_material"][:-1], r"materials must have shape \(9,\)"),
    ("regions", lambda ds: ds["stroke_region"][:-1], r"regions must have shape \(9,\)"),
    ("regions", lambda ds: np.zeros(9, int), "regions must hold at least two distinct values"),
])
def test_bad_input_names_the_argument(small, name, bad, match):
    kwargs = dict(zip(("fs", "signals", "materials", "regions"), _args(small)[:4], strict=True),
                  grid=GRID, seeds=[0], progress=False)
    kwargs[name] = bad(small) if callable(bad) else bad
    with pytest.raises(ValueError, match=match):
        select_classifier(**kwargs)


def test_a_non_numeric_seed_is_a_type_error(small):
    with pytest.raises(TypeError, match=r"seeds\[0\] must be an int"):
        select_classifier(*_args(small)[:4], grid=GRID, seeds=["0"], progress=False)
