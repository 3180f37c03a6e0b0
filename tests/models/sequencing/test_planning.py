"""Planning on the phase model: rollouts, prototypes and the task planner.

On the hand-built three-phase model of :mod:`tests.models.sequencing.helpers`.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.dmp import Primitive
from models.phase import CONTACT_COLUMNS, PLANNING_COLUMNS
from models.sequencing import (
    TaskPlanner,
    applicable_primitives,
    expand_prototypes,
    initial_phase,
    phase_actions,
    primitive_actions,
    rollout_batch,
)
from tests.models.sequencing.helpers import (
    BOTH,
    COL,
    DA,
    DS,
    DT,
    GRASP,
    GRASP_Y,
    LIFT,
    LIFTED,
    NOISE,
    NONE,
    REG,
    RELEASE,
    STARTS,
    TASK_LEFT,
    TASK_UP,
    WAVE,
    make_library,
    make_planner,
    start_state,
    toy_model,
)


@pytest.fixture(scope="module")
def library():
    return make_library()


@pytest.fixture(scope="module")
def lift_planner(library) -> TaskPlanner:
    return make_planner("lift").fit(toy_model(), *library, STARTS)


@pytest.fixture(scope="module")
def push_planner(library) -> TaskPlanner:
    return make_planner("push-left").fit(toy_model(), *library, STARTS)


# ---------------------------------------------------------------------- model execution


def reference_rollout(model, s0, z0, actions):
    """Maximum-likelihood rollout written out step by step: the exit/entry transition matrix
    from its formula, the phase marginal pushed through it, the mean dynamics of its argmax."""
    trans = model.transitions_
    k = model.n_phases
    belief = np.eye(k)[z0]
    states, phases = [np.array(s0, float)], [z0]
    for a in actions:
        s = states[-1]
        phi = np.append((s - model.feature_mean_) / model.feature_scale_, 1.0)
        T = np.zeros((k, k))
        for i in range(k):
            targets = [j for j in range(k) if j != i and trans.mask[i, j]]
            beta = 1.0 / (1.0 + np.exp(-trans.exit_weights[i] @ phi)) if targets else 0.0
            logits = np.array([trans.entry_weights[i, j] @ phi for j in targets])
            entry = np.exp(logits - logits.max()) / np.exp(logits - logits.max()).sum() if \
                targets else []
            T[i, i] = 1.0 - beta
            for j, e in zip(targets, entry, strict=True):
                T[i, j] = beta * e
        belief = belief @ T
        belief /= belief.sum()
        z = int(np.argmax(belief))
        x = np.concatenate([s[model.regressor_columns_], a, [1.0]])
        states.append(model.dynamics_[z] @ x)
        phases.append(z)
    return np.array(states), np.array(phases)


def test_deterministic_rollout_equals_the_marginal_propagation(library):
    model = toy_model()
    prims, _ = library
    s0 = start_state()
    acts = phase_actions(prims[GRASP], s0, DT, settle_steps=10)
    S, Z = rollout_batch(model, s0, NONE, acts, 3, rng=0, deterministic=True)
    assert S.shape == (3, len(acts) + 1, DS) and Z.shape == (3, len(acts) + 1)
    assert Z.dtype == np.int64
    S_ref, Z_ref = reference_rollout(model, s0, NONE, acts)
    for m in range(3):  # all samples equal
        assert_allclose(S[m], S_ref, rtol=1e-12, atol=1e-15)
        assert_array_equal(Z[m], Z_ref)
    # the grasp reaches phase 1 when the left hand passes 0.12 m; the hand then holds the box
    switch = int(np.argmax(Z_ref == BOTH))
    assert 0 < switch < len(acts) and set(Z_ref[switch:]) == {BOTH}
    assert S_ref[switch - 1, COL["left_rel_y"]] < GRASP_Y + 0.01
    assert_allclose(S_ref[-1, COL["left_rel_y"]], S_ref[switch - 1, COL["left_rel_y"]])
    assert_allclose(S_ref[-1, list(CONTACT_COLUMNS)], [1.0, 1.0, 1.0])


def test_deterministic_marginal_differs_from_a_single_path():
    """A soft exit: the marginal lags a most-likely-phase-per-step path."""
    model = toy_model()
    model.transitions_.exit_weights[NONE] = 0.0
    model.transitions_.exit_weights[NONE, -1] = np.log(0.3 / 0.7)  # exit w.p. 0.3 per step
    s0 = start_state()
    acts = np.zeros((4, DA))
    _, Z = rollout_batch(model, s0, NONE, acts, 1, deterministic=True)
    # p(still in phase 0) = 0.7^t: 0.7, 0.49, 0.343 -> phase 1 from step 2 on
    assert_array_equal(Z[0], [0, 0, 1, 1, 1])
    assert_array_equal(reference_rollout(model, s0, NONE, acts)[1], Z[0])
    # the most likely phase of each step given the last one never leaves phase 0
    _, path, _ = model.sample(s0, NONE, acts, 5, deterministic=True)
    assert_array_equal(path, [0, 0, 0, 0, 0])


def test_stochastic_rollout_without_noise_follows_the_mean_dynamics(library):
    model = toy_model()
    prims, _ = library
    s0 = start_state()
    acts = phase_actions(prims[GRASP], s0, DT, settle_steps=5)
    S, Z = rollout_batch(model, s0, NONE, acts, 16, rng=3, state_noise_scale=0.0)
    assert S.shape == (16, len(acts) + 1, DS)
    reg = model.regressor_columns_
    level = list(CONTACT_COLUMNS)  # they keep their spread about the phase's level
    free = np.setdiff1d(np.arange(DS), level)
    for t in range(len(acts)):
        X = np.hstack([S[:, t, reg], np.tile(acts[t], (16, 1)), np.ones((16, 1))])
        expected = np.einsum("mij,mj->mi", model.dynamics_[Z[:, t + 1]], X)
        assert_allclose(S[:, t + 1, free], expected[:, free], rtol=1e-12, atol=1e-15)
        assert np.all(np.abs(S[:, t + 1, level] - expected[:, level]) < 6 * np.sqrt(NOISE))
    # only allowed moves, and every sample takes the (sharp) grasp transition
    moves = set(zip(Z[:, :-1].ravel(), Z[:, 1:].ravel(), strict=True))
    assert moves <= {(0, 0), (0, 1), (1, 1)}
    assert np.all(Z[:, -1] == BOTH)
    # the sampled switch steps spread a few steps about the maximum-likelihood one
    _, Z_ml = rollout_batch(model, s0, NONE, acts, 1, deterministic=True)
    _, Z = rollout_batch(model, s0, NONE, acts, 400, rng=4, state_noise_scale=0.0)
    offset = np.argmax(Z == BOTH, axis=1) - np.argmax(Z_ml[0] == BOTH)
    assert abs(np.median(offset)) <= 1 and np.all(np.abs(offset) <= 12)
    assert 1.2 < offset.std() < 2.5


def test_stochastic_rollout_samples_the_transition_probability():
    model = toy_model()
    model.transitions_.exit_weights[NONE] = 0.0
    model.transitions_.exit_weights[NONE, -1] = np.log(0.3 / 0.7)
    _, Z = rollout_batch(model, start_state(), NONE, np.zeros((1, DA)), 4000, rng=1,
                         state_noise_scale=0.0)
    share = np.mean(Z[:, 1] == BOTH)
    assert abs(share - 0.3) < 3 * np.sqrt(0.3 * 0.7 / 4000)
    assert set(np.unique(Z[:, 1])) == {NONE, BOTH}


def test_state_noise_scale_scales_the_auto_regressed_columns_noise_only():
    """The auto-regressed columns' step noise is ``scale`` times the fitted one; the level
    (contact) columns keep theirs: it is a spread about the phase's level."""
    model = toy_model(noise=1e-4)
    s0 = start_state()
    acts = np.zeros((1, DA))
    level = list(CONTACT_COLUMNS)
    for scale in (1.0, 2.0, 0.25):
        S, _ = rollout_batch(model, s0, LIFTED, acts, 20000, rng=2, state_noise_scale=scale)
        step = S[:, 1] - S[:, 0]
        step[:, level] = S[:, 1, level] - [1.0, 1.0, 0.0]
        expected = np.full(DS, scale * 1e-2)
        expected[level] = 1e-2
        assert_allclose(step.std(axis=0), expected, rtol=0.03)
        assert np.all(np.abs(step.mean(axis=0)) < 4 * expected / np.sqrt(20000))
    a, _ = rollout_batch(model, s0, LIFTED, acts, 5, rng=4)
    b, _ = rollout_batch(model, s0, LIFTED, acts, 5, rng=4)
    assert_array_equal(a, b)  # seeded


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"state": np.zeros(DS - 1)}, "state"),
        ({"actions": np.zeros((3, DA + 1))}, "actions"),
        ({"actions": np.zeros(DA)}, "actions"),
        ({"n_samples": 0}, "n_samples"),
        ({"phase": 3}, "phase"),
        ({"phase": -1}, "phase"),
        ({"state_noise_scale": -0.5}, "state_noise_scale"),
        ({"state_noise_scale": np.nan}, "state_noise_scale"),
    ],
)
def test_rollout_batch_bad_arguments(kwargs, match):
    args = {"state": start_state(), "phase": 0, "actions": np.zeros((3, DA)), "n_samples": 2,
            **kwargs}
    with pytest.raises(ValueError, match=match):
        rollout_batch(toy_model(), args.pop("state"), args.pop("phase"), args.pop("actions"),
                      args.pop("n_samples"), **args)


def test_rollout_batch_refuses_a_diverging_state():
    model = toy_model()
    model.dynamics_[NONE, COL["box_x"], REG.index(COL["box_x"])] = 1e200  # explodes
    with pytest.raises(ValueError, match="diverged at step 2"):
        rollout_batch(model, start_state(), NONE, np.zeros((5, DA)), 1, deterministic=True)


def test_initial_phase_reads_the_contact_flags():
    model = toy_model()
    assert initial_phase(model, start_state()) == NONE
    held = start_state()
    held[[COL["left_active"], COL["right_active"]]] = 1.0
    assert initial_phase(model, held) == BOTH
    held[COL["table_active"]] = 0.0
    assert initial_phase(model, held) == LIFTED
    with pytest.raises(ValueError, match="state"):
        initial_phase(model, np.zeros(3))


def test_primitive_actions_start_in_the_object_frame(library):
    prims, _ = library
    grasp = prims[GRASP]
    s0 = start_state()
    hand = primitive_actions(grasp, s0, DT, settle_steps=7)
    obj = Primitive(grasp.name, grasp.dmp, grasp.hands, frame="object_start")
    acts = primitive_actions(obj, s0, DT)
    _, _, Yd = grasp.rollout(np.zeros(6), DT)
    assert_array_equal(hand[:len(Yd)], Yd)
    assert_array_equal(hand[len(Yd):], 0.0)
    assert hand.shape == (len(Yd) + 7, 6)
    # started at the hands' positions relative to the box instead of zero: the goal-attractor
    # DMP then ends at its goal, so the hands travel goal - start
    travelled = acts.sum(axis=0) * DT
    start = s0[:6]
    assert_allclose(travelled, grasp.dmp.goal_ - start, atol=2e-3)
    with pytest.raises(ValueError, match="not in hands"):
        primitive_actions(grasp, s0, DT, hands=("right_hand",))


# ---------------------------------------------------------------------- prototypes


def test_applicable_primitives(library):
    _, entries = library
    assert applicable_primitives(entries, NONE) == [GRASP, WAVE, TASK_LEFT, TASK_UP]
    assert applicable_primitives(entries, BOTH) == [LIFT, TASK_LEFT, TASK_UP]
    assert applicable_primitives(entries, np.int64(LIFTED)) == [RELEASE, TASK_LEFT, TASK_UP]
    assert applicable_primitives(entries, 7) == [TASK_LEFT, TASK_UP]
    assert applicable_primitives([], 0) == []


def test_expand_prototypes_follows_the_successful_primitives(library):
    model = toy_model()
    prims, entries = library
    protos = expand_prototypes(model, prims, entries, STARTS, DT, 10, max_depth=5)
    # wave and release leave the phase unchanged, task primitives end the trial
    assert [(p.start, p.prefix, p.phase) for p in protos] == [
        (0, (), NONE), (0, (GRASP,), BOTH), (0, (GRASP, LIFT), LIFTED),
        (1, (), NONE), (1, (GRASP,), BOTH), (1, (GRASP, LIFT), LIFTED),
    ]
    assert_array_equal(protos[0].state, STARTS[0])
    assert protos[0].state is not STARTS[0]
    # each prototype is the maximum-likelihood end of its primitive from its parent
    for parent, child in ((0, 1), (1, 2), (3, 4), (4, 5)):
        p, c = protos[parent], protos[child]
        acts = phase_actions(prims[c.prefix[-1]], p.state, DT, 10)
        S, Z = rollout_batch(model, p.state, p.phase, acts, 1, deterministic=True)
        assert_array_equal(c.state, S[0, -1])
        assert c.phase == Z[0, -1]
    # the lifted box: lift moves the hands 5 cm up, held from 1 cm on
    assert_allclose(protos[2].state[COL["box_height"]], 0.05, atol=2e-3)
    assert_allclose(protos[2].state[COL["box_y"]], 0.05, atol=1e-9)
    assert_allclose(protos[5].state[COL["box_y"]], -0.05, atol=1e-9)
    shallow = expand_prototypes(model, prims, entries, STARTS[:1], DT, 10, max_depth=1)
    assert [p.prefix for p in shallow] == [(), (GRASP,)]
    assert [p.prefix for p in expand_prototypes(model, prims, entries, STARTS[:1], DT, 10,
                                                max_depth=0)] == [()]


def test_expand_prototypes_bad_start_states(library):
    with pytest.raises(ValueError, match="start_states"):
        expand_prototypes(toy_model(), *library, np.zeros((2, DS - 1)), DT, 0)
    with pytest.raises(ValueError, match="start_states"):
        expand_prototypes(toy_model(), *library, np.zeros((0, DS)), DT, 0)


# ---------------------------------------------------------------------- the planner


def check_policy(planner, entries):
    pol = planner.policy_
    assert pol.converged_
    assert planner.action_names_ == ["grasp", "wave", "lift", "release", "task_left", "task_up"]
    assert_array_equal(pol.terminal_actions_, [TASK_LEFT, TASK_UP])
    for i, p in enumerate(planner.prototypes_):
        allowed = applicable_primitives(entries, p.phase)
        assert int(pol.policy_[i]) in allowed
        assert_array_equal(pol.action_mask_[i], np.isin(np.arange(6), allowed))
        assert np.all(np.isneginf(pol.q_values_[i, ~pol.action_mask_[i]]))
    # extended states: the planning features, then the phase
    ext = planner.extended([p.state for p in planner.prototypes_],
                           [p.phase for p in planner.prototypes_])
    assert_array_equal(pol.prototypes_, ext)
    assert ext.shape == (6, len(PLANNING_COLUMNS) + 1)


def test_lift_planner_grasps_lifts_and_lifts_again(lift_planner, library):
    _, entries = library
    check_policy(lift_planner, entries)
    pol = lift_planner.policy_
    assert_array_equal(pol.policy_, [GRASP, LIFT, TASK_UP] * 2)
    assert lift_planner.sequences() == {("grasp", "lift", "task_up"): 2}
    # the rewards: task_up from the lifted box ends at 5 + 10 cm height, 5 cm from the centre
    lifted = [2, 5]
    assert_allclose(pol.rewards_[lifted, TASK_UP], 10 * 0.15 - 5 * 0.05, atol=0.03)
    assert_array_equal(pol.rewards_[:, [GRASP, WAVE, LIFT, RELEASE]], 0.0)  # not terminal
    # value of the start: two primitives, then the reward
    assert_allclose(pol.value(pol.prototypes_[[0, 3]]), 0.99**2 * pol.rewards_[lifted, TASK_UP],
                    rtol=0.02)


def test_push_planner_grasps_and_pushes(push_planner, library):
    _, entries = library
    check_policy(push_planner, entries)
    pol = push_planner.policy_
    assert_array_equal(pol.policy_[[0, 1, 3, 4]], [GRASP, TASK_LEFT] * 2)
    assert push_planner.sequences() == {("grasp", "task_left"): 2}
    # pushing the held box 10 cm to the left earns 1; the free hands do not move it
    assert_allclose(pol.rewards_[[1, 4], TASK_LEFT], 1.0, atol=0.03)
    assert_allclose(pol.rewards_[[0, 3], TASK_LEFT], 0.0, atol=0.03)
    assert_allclose(pol.value(pol.prototypes_[[0, 3]]), 0.95 * pol.rewards_[[1, 4], TASK_LEFT],
                    rtol=0.03)


def test_planner_is_seeded(library, lift_planner):
    again = make_planner("lift").fit(toy_model(), *library, STARTS)
    assert_array_equal(again.policy_.theta_, lift_planner.policy_.theta_)
    assert_array_equal(again.policy_.next_state_samples_,
                       lift_planner.policy_.next_state_samples_)


def test_planner_samples_the_model_with_its_state_noise_scale(library):
    """The planner's model executions are ``rollout_batch`` draws at its
    ``state_noise_scale``: the same draws for the same seed, and the auto-regressed columns'
    spread about the mean execution shrinks with the scale."""
    model = toy_model(noise=1e-6)
    prims, entries = library
    spreads = {}
    for scale in (1.0, 0.1):
        planner = make_planner("lift", state_noise_scale=scale).fit(model, prims, entries,
                                                                    STARTS)
        assert planner.state_noise_scale == scale
        draw = planner.model_sampler(model, prims)
        S, _ = draw(0, GRASP, 200, np.random.default_rng(3))
        proto = planner.prototypes_[0]
        acts = phase_actions(prims[GRASP], proto.state, DT, planner.settle_steps())
        S_ref, _ = rollout_batch(model, proto.state, proto.phase, acts, 200,
                                 np.random.default_rng(3), state_noise_scale=scale)
        assert_array_equal(S, S_ref)
        spreads[scale] = S[:, -1, COL["box_x"]].std()
    assert spreads[0.1] < 0.5 * spreads[1.0]


def test_planner_with_a_sampler(library):
    """Transitions from a sampler instead of the model: a lift that always fails."""
    model = toy_model()
    prims, entries = library
    planner = make_planner("lift", max_depth=5)
    calls = []

    def sampler(i, a, m, rng):
        calls.append((i, a))
        proto = planner.prototypes_[i]
        acts = phase_actions(prims[a], proto.state, DT, planner.settle_steps())
        S, Z = rollout_batch(model, proto.state, proto.phase, acts, m, rng)
        if a == LIFT:  # the box slips: back where it was, still on the table
            S[:, -1], Z[:, -1] = proto.state, proto.phase
        return S, Z[:, -1]

    planner.fit(model, prims, entries, STARTS[:1], sampler=sampler)
    assert len(planner.prototypes_) == 3  # the prototypes still come from the model
    applicable = {i: applicable_primitives(entries, p.phase)
                  for i, p in enumerate(planner.prototypes_)}
    assert sorted(calls) == sorted((i, a) for i, acts in applicable.items() for a in acts)
    # grasp, then lift the box by the task primitive alone (10 cm, 5 cm from the centre)
    pol = planner.policy_
    assert_array_equal(pol.policy_[:2], [GRASP, TASK_UP])
    assert planner.sequences() == {("grasp", "task_up"): 1}
    assert_allclose(pol.rewards_[1, TASK_UP], 10 * 0.1 - 5 * 0.05, atol=0.03)
    assert_allclose(pol.value(pol.prototypes_[:1]), 0.99 * pol.rewards_[1, TASK_UP], rtol=0.02)


def test_planner_settle_steps_and_bad_input(library):
    assert make_planner("lift", settle_time=0.3, dt=0.01).settle_steps() == 30
    assert make_planner("lift", settle_time=0.0).settle_steps() == 0
    prims, entries = library
    with pytest.raises(ValueError, match="same length"):
        make_planner("lift").fit(toy_model(), prims[:-1], entries, STARTS)
    with pytest.raises(ValueError, match="n_samples"):
        make_planner("lift", n_samples=0).fit(toy_model(), prims, entries, STARTS)
    with pytest.raises(ValueError, match="not fitted"):
        make_planner("lift").sequences()

