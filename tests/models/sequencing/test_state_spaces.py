"""The states a task bundle is learned on: the phase state and the sensed state.

Column bookkeeping (planning features, pattern columns, task rewards on the sensed columns),
phase names from sensed levels, and the sensed training sequences (seeded, no ground truth).
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.phase import (
    FIRST_SAMPLE,
    PLANNING_COLUMNS,
    SENSED_LEVEL_COLUMNS,
    SENSED_STATE_NAMES,
    STARHMM,
    STATE_NAMES,
    SensorModel,
    demonstration_sequence,
    make_synthetic_demonstrations,
    sensed_dynamic_transition_features,
    sensed_sequence,
)
from models.sequencing import (
    PATTERN_NAMES,
    STATE_SPACES,
    LiftTask,
    PushLeftTask,
    make_task,
    phase_contact_patterns,
    phase_names,
    state_space,
    training_sequences,
)
from models.sequencing._learning import spread_start_states

PLANNED = ("box_x", "box_y", "box_height", "left_rel_x", "left_rel_y", "left_rel_z",
           "right_rel_x", "right_rel_y", "right_rel_z")


def test_both_spaces_plan_on_the_same_named_features():
    assert sorted(STATE_SPACES) == ["phase", "sensed"]
    phase, sensed = state_space("phase"), state_space("sensed")
    assert phase.planning_columns == tuple(PLANNING_COLUMNS)
    assert tuple(STATE_NAMES[c] for c in phase.planning_columns) == PLANNED
    assert tuple(SENSED_STATE_NAMES[c] for c in sensed.planning_columns) == PLANNED
    assert_array_equal(sensed.planning_columns, [17, 18, 16, 0, 1, 2, 3, 4, 5])
    assert sensed.pattern_columns == tuple(SENSED_LEVEL_COLUMNS) == (7, 12, 21)
    assert [SENSED_STATE_NAMES[c] for c in sensed.pattern_columns] == [
        "left_area", "right_area", "box_lift"]
    assert sensed.off_table_cue and not phase.off_table_cue
    assert sensed.column("box_y") == 18 and phase.column("box_y") == 15
    # the sensed model predicts its pattern columns by levels (the names read them), and its
    # transitions read no level column
    params = sensed.model_params()
    assert params["level_columns"] == (7, 12, 21)
    assert params["feature_map"] is sensed_dynamic_transition_features


def test_state_space_bad_names():
    with pytest.raises(ValueError, match="state must be one of"):
        state_space("flags")
    with pytest.raises(ValueError, match="no column 'left_active'"):
        state_space("sensed").column("left_active")


def _sensed_path(box_y, box_height) -> np.ndarray:
    p = np.full((len(box_y), len(SENSED_STATE_NAMES)), 7.0)  # other columns: not read
    p[:, 18], p[:, 16] = box_y, box_height
    return p


def test_task_rewards_read_the_sensed_columns():
    lift = make_task("lift", SENSED_STATE_NAMES)
    push = make_task("push-left", SENSED_STATE_NAMES)
    assert isinstance(lift, LiftTask) and isinstance(push, PushLeftTask)
    paths = np.stack([_sensed_path([0.0, 0.02, 0.03], [0.0, 0.05, 0.12]),
                      _sensed_path([0.1, 0.05, 0.02], [0.0, 0.03, -0.01])])
    assert_allclose(lift.reward(paths, True), [10 * 0.12 - 5 * 0.03, 0.0 - 5 * 0.02],
                    rtol=1e-12)
    assert_allclose(push.reward(paths, False), [10 * 0.03 - 20 * 0.12, 10 * -0.08 - 20 * 0.03],
                    rtol=1e-12)
    # the default is the phase state: the same numbers in its columns
    phase = np.zeros((2, 3, len(STATE_NAMES)))
    phase[..., 15], phase[..., 12] = paths[..., 18], paths[..., 16]
    assert_allclose(make_task("lift").reward(phase, True), lift.reward(paths, True),
                    rtol=1e-12)
    with pytest.raises(ValueError, match="state_names must name a column 'box_y'"):
        make_task("lift", ("box_height", "box_x"))


def test_phase_names_from_sensed_levels_read_the_lift_cue_inverted():
    cols = list(SENSED_LEVEL_COLUMNS)
    model = STARHMM(5)
    model.dynamics_ = np.zeros((5, len(SENSED_STATE_NAMES), 3))
    model.level_columns_ = np.array(cols)
    # learned levels: tactile areas (10 cm^2 units), lift indicator in [-1, 1]
    levels = [[0.0, 0.0, -0.01], [0.75, 0.0, 0.0], [0.0, 0.71, 0.02], [0.88, 0.87, 0.03],
              [0.97, 0.96, 0.99]]
    model.dynamics_[:, cols, -1] = levels
    assert_array_equal(phase_contact_patterns(model, cols, off_table_cue=True),
                       [list(p) for p in PATTERN_NAMES])
    assert phase_names(model, cols, off_table_cue=True) == list(PATTERN_NAMES.values())
    # read without the inversion, the resting phases are "in the air" and lifted is "both"
    assert phase_names(model, cols) == ["phase0", "phase1", "phase2", "lifted", "both"]


@pytest.fixture(scope="module")
def demos():
    return make_synthetic_demonstrations(3, n_steps=260, dt=0.01, random_state=4)


def test_sensed_sequences_are_seeded_and_never_read_the_phase(demos):
    space = state_space("sensed")
    a = space.sequences(demos, 1.0, 11)
    b = space.sequences(demos, 1.0, np.random.default_rng(11))
    c = space.sequences(demos, 1.0, 12)
    assert len(a) == 3
    for (sa, aa), (sb, ab), (sc, _), d in zip(a, b, c, demos, strict=True):
        assert sa.shape == (len(d["t"]) - FIRST_SAMPLE, 22) and aa.shape == (len(sa), 12)
        assert_array_equal(sa, sb)
        assert_array_equal(aa, ab)
        assert not np.allclose(sa, sc)
    # the generator runs on from one demonstration to the next, as sensed_sequence's
    rng = np.random.default_rng(11)
    first = sensed_sequence(dict(demos[0]), SensorModel(1.0), rng)[0]
    second = sensed_sequence(dict(demos[1]), SensorModel(1.0), rng)[0]
    assert_array_equal(a[0][0], first)
    assert_array_equal(a[1][0], second)
    # labels are not an input: scrambling them changes nothing
    scrambled = [dict(d, phase=np.zeros_like(d["phase"])) for d in demos]
    assert_array_equal(space.sequences(scrambled, 1.0, 11)[2][0], a[2][0])
    # 3x noise: the same draws, about three times the deviation from the noise-free state (the
    # hands relative to the tracked box: linear in the noise but for the rotation error's
    # second order)
    quiet = space.sequences(demos[:1], 1e-9, 11)[0][0]
    loud = space.sequences(demos[:1], 3.0, 11)[0][0]
    one = a[0][0]
    hands = slice(0, 6)
    ratio = np.std(loud[:, hands] - quiet[:, hands]) / np.std(one[:, hands] - quiet[:, hands])
    assert 2.8 < ratio < 3.2


def test_phase_sequences_are_the_demonstration_sequences(demos):
    for (s, a), d in zip(state_space("phase").sequences(demos), demos, strict=True):
        s0, a0 = demonstration_sequence(d)
        assert_array_equal(s, s0)
        assert_array_equal(a, a0)


def test_training_sequences_are_the_bundles_own(demos):
    """What learn_task_bundle learns from: the sensed state's noise from default_rng([seed,
    4099]) for an int seed, one draw of a Generator otherwise; the phase state has none."""
    space = state_space("sensed")
    mine = training_sequences(demos, "sensed", 2.0, 5)
    ref = space.sequences(demos, 2.0, np.random.default_rng([5, 4099]))
    for (sa, aa), (sb, ab) in zip(mine, ref, strict=True):
        assert_array_equal(sa, sb)
        assert_array_equal(aa, ab)
    gen = np.random.default_rng(8)
    from_gen = training_sequences(demos, "sensed", 1.0, gen)
    expected = space.sequences(demos, 1.0,
                               np.random.default_rng(np.random.default_rng(8).integers(2**63)))
    assert_array_equal(from_gen[0][0], expected[0][0])
    phase = training_sequences(demos, "phase", 3.0, 5)
    assert_array_equal(phase[1][0], demonstration_sequence(dict(demos[1]))[0])
    with pytest.raises(ValueError, match="state must be one of"):
        training_sequences(demos, "joints")


def test_sensed_sequences_bad_input(demos):
    with pytest.raises(ValueError, match="noise_scale"):
        state_space("sensed").sequences(demos, 0.0, 1)
    with pytest.raises(ValueError, match="misses the keys"):
        state_space("sensed").sequences([{"t": np.zeros(30)}], 1.0, 1)


def test_start_states_spread_over_the_named_box_y_column():
    rng = np.random.default_rng(3)
    first = rng.normal(size=(9, len(SENSED_STATE_NAMES)))
    first[:, 18] = np.linspace(-0.1, 0.1, 9)[rng.permutation(9)]
    pick = spread_start_states(first, 3, box_y_column=18)
    assert_allclose(first[pick, 18], [-0.1, 0.0, 0.1], atol=1e-12)
