import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from models.npdp import NPDPPolicyIteration

GOAL, N_POS, GAMMA, PRIZE = 6, 10, 0.9, 20.0
LEFT, RIGHT, FINISH = 0, 1, 2


def chain_sampler(slip=0.0, m=1):
    def sampler(state, action, rng):
        x = state[0]
        step = {LEFT: -1.0, RIGHT: 1.0, FINISH: 0.0}[action]
        moved = rng.uniform(size=m) >= slip
        nx = np.clip(x + step * moved, 0, N_POS - 1)
        return nx[:, None]

    return sampler


def chain_reward(state, action):
    if action == FINISH:
        return PRIZE if state[0] == GOAL else 0.0
    return -1.0


def closed_form_value(k, slip=0.0):
    """Optimal value at distance k from the goal (move towards it, then finish)."""
    v = PRIZE
    for _ in range(k):
        v = (-1.0 + (1 - slip) * GAMMA * v) / (1.0 - slip * GAMMA)
    return v


def optimal_action(x):
    return RIGHT if x < GOAL else LEFT if x > GOAL else FINISH


def test_discrete_chain_closed_form():
    protos = np.arange(N_POS, dtype=float)[:, None]
    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=1, random_state=0)
    pi.fit(protos, ["left", "right", "finish"], chain_sampler(), chain_reward,
           terminal_actions=["finish"], initial_policy=np.zeros(N_POS, dtype=int))
    assert pi.converged_ and pi.n_iter_ <= 20
    assert_array_equal(pi.policy_, [optimal_action(x) for x in range(N_POS)])
    v = [closed_form_value(abs(x - GOAL)) for x in range(N_POS)]
    assert_allclose(pi.value(protos), v, rtol=1e-10)
    assert_allclose(pi.theta_, v, rtol=1e-10)


def test_stochastic_continuous_chain_finds_optimal_policy():
    protos = np.arange(N_POS, dtype=float)[:, None]
    pi = NPDPPolicyIteration(0.25, GAMMA, n_samples=200, random_state=1)
    pi.fit(protos, 3, chain_sampler(slip=0.2, m=200), chain_reward, terminal_actions=[FINISH])
    assert pi.converged_ and pi.n_iter_ <= 20
    assert_array_equal(pi.policy_, [optimal_action(x) for x in range(N_POS)])
    v = np.array([closed_form_value(abs(x - GOAL), slip=0.2) for x in range(N_POS)])
    assert_allclose(pi.value(protos), v, rtol=0.15)  # 200 samples: slip frequencies vary
    # exact against the closed form of the empirical model (per-state slip frequencies)
    S = pi.next_state_samples_
    v_emp = np.zeros(N_POS)
    v_emp[GOAL] = PRIZE
    for x in list(range(GOAL - 1, -1, -1)) + list(range(GOAL + 1, N_POS)):
        a, nxt = (RIGHT, x + 1) if x < GOAL else (LEFT, x - 1)
        p = np.mean(S[a, x, :, 0] == x)
        v_emp[x] = (-1.0 + GAMMA * (1 - p) * v_emp[nxt]) / (1.0 - GAMMA * p)
    assert_allclose(pi.value(protos), v_emp, rtol=1e-3)
    # the Nadaraya-Watson posterior generalises between prototypes
    probs = pi.action_probabilities(np.array([[2.1], [8.4], [6.0]]))
    assert_allclose(probs.sum(1), 1.0)
    assert_array_equal(np.argmax(probs, 1), [RIGHT, LEFT, FINISH])


def multiphase_problem():
    """Phase 0 until 'grasp' at x = 2 (phase 1); 'finish' pays only in phase 1 at the goal."""
    GRASP = 3

    def sampler(state, action, rng):
        x, ph = state
        if action == GRASP:
            return np.array([[x, 1.0 if x == 2 else ph]])
        step = {LEFT: -1.0, RIGHT: 1.0, FINISH: 0.0}[action]
        return np.array([[np.clip(x + step, 0, N_POS - 1), ph]])

    def reward(state, action):
        if action == FINISH:
            return PRIZE if (state[0] == GOAL and state[1] == 1) else 0.0
        return -1.0

    protos = np.array([[x, p] for p in (0.0, 1.0) for x in range(N_POS)])
    return protos, sampler, reward


def test_multiphase_chain_needs_the_phase():
    protos, sampler, reward = multiphase_problem()
    pi = NPDPPolicyIteration(0.2, GAMMA, discrete_dims=[1], n_samples=1)
    pi.fit(protos, ["left", "right", "finish", "grasp"], sampler, reward,
           terminal_actions=["finish"])
    assert pi.converged_ and pi.n_iter_ <= 20
    pol = dict(zip(map(tuple, protos), pi.policy_, strict=True))
    # phase 0: walk to x = 2 and grasp; phase 1: walk to the goal and finish
    assert [pol[(x, 0.0)] for x in range(5)] == [RIGHT, RIGHT, 3, LEFT, LEFT]
    assert [pol[(x, 1.0)] for x in range(N_POS)] == [optimal_action(x) for x in range(N_POS)]
    # value from (0, phase 0): 2 moves, grasp, 4 moves, finish
    v = -sum(GAMMA**t for t in range(7)) + GAMMA**7 * PRIZE
    assert_allclose(pi.value(np.array([[0.0, 0.0]])), v, rtol=1e-3)


def test_save_load_and_determinism(tmp_path):
    protos = np.arange(N_POS, dtype=float)[:, None]
    a = NPDPPolicyIteration(0.3, GAMMA, n_samples=20, random_state=5)
    a.fit(protos, 3, chain_sampler(0.3, 20), chain_reward, terminal_actions=[FINISH])
    b = NPDPPolicyIteration(0.3, GAMMA, n_samples=20, random_state=5)
    b.fit(protos, 3, chain_sampler(0.3, 20), chain_reward, terminal_actions=[FINISH])
    assert_array_equal(a.theta_, b.theta_)
    loaded = NPDPPolicyIteration.load(a.save(tmp_path / "policy"))
    q = np.linspace(0, 9, 25)[:, None]
    assert_allclose(loaded.action_probabilities(q), a.action_probabilities(q))
    assert loaded.action_names_ == a.action_names_
    assert_array_equal(loaded.terminal_actions_, [FINISH])


def test_sampler_done_flags_are_absorbing():
    protos = np.arange(N_POS, dtype=float)[:, None]

    def sampler(state, action, rng):  # finishing only works half of the time
        s = chain_sampler()(state, action, rng)
        return np.repeat(s, 2, axis=0), np.array([action == FINISH, False])

    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=2)
    pi.fit(protos, 3, sampler, chain_reward)
    # at the goal, finish pays 20 and half the time you may finish again: V = 20 / (1 - 0.45)
    assert_allclose(pi.value(np.array([[float(GOAL)]])), PRIZE / (1 - 0.5 * GAMMA), rtol=1e-10)


@pytest.mark.parametrize(
    ("kwargs", "fit_kwargs", "match"),
    [
        ({"gamma": 1.0}, {}, "gamma"),
        ({"bandwidth": 0.0}, {}, "bandwidth"),
        ({"discrete_dims": [4]}, {}, "discrete_dims"),
        ({}, {"terminal_actions": ["jump"]}, "terminal_actions"),
        ({}, {"terminal_actions": [7]}, "terminal_actions"),
        ({}, {"actions": ["a", "a"]}, "actions"),
        ({}, {"sampler": lambda s, a, rng: np.zeros((3, 1))}, "sampler"),
        ({}, {"reward": lambda s, a: np.nan}, "reward"),
        ({}, {"initial_policy": np.full(N_POS, 5)}, "initial_policy"),
        ({"n_samples": 1}, {"prototype_states": np.zeros((0, 1))}, "prototype_states"),
    ],
)
def test_bad_input(kwargs, fit_kwargs, match):
    params = {"bandwidth": 0.3, "gamma": GAMMA, "n_samples": 1, **kwargs}
    args = {"prototype_states": np.arange(N_POS, dtype=float)[:, None], "actions": 3,
            "sampler": chain_sampler(), "reward": chain_reward, **fit_kwargs}
    pi = NPDPPolicyIteration(params.pop("bandwidth"), params.pop("gamma"), **params)
    with pytest.raises(ValueError, match=match):
        pi.fit(args.pop("prototype_states"), args.pop("actions"), args.pop("sampler"),
               args.pop("reward"), **args)


# ---------------------------------------------------------------------- action masks


def recording_sampler(calls):
    """The deterministic chain sampler, recording every (state, action) it is asked for."""
    base = chain_sampler()

    def sampler(state, action, rng):
        calls.append((float(state[0]), int(action)))
        return base(state, action, rng)

    return sampler


def blocked_right_at_3():
    """'right' forbidden at x = 3: the goal cannot be reached from x <= 3."""
    mask = np.ones((N_POS, 3), dtype=bool)
    mask[3, RIGHT] = False
    return mask


def test_action_mask_is_never_sampled_nor_chosen():
    protos = np.arange(N_POS, dtype=float)[:, None]
    mask = blocked_right_at_3()
    mask[GOAL, [LEFT, RIGHT]] = False  # at the goal only 'finish'
    mask[0, LEFT] = False
    calls = []
    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=1, random_state=0)
    pi.fit(protos, ["left", "right", "finish"], recording_sampler(calls), chain_reward,
           terminal_actions=["finish"], action_mask=mask)
    assert sorted(calls) == sorted((float(x), a) for x, a in zip(*np.nonzero(mask), strict=True))
    assert len(calls) == mask.sum() == 3 * N_POS - 4
    assert pi.converged_
    assert_array_equal(pi.action_mask_, mask)
    assert pi.action_mask_.dtype == bool
    assert np.all(mask[np.arange(N_POS), pi.policy_])
    for p in pi.policy_history_:
        assert np.all(mask[np.arange(N_POS), p])
    assert np.all(np.isneginf(pi.q_values_[~mask]))
    assert np.all(np.isfinite(pi.q_values_[mask]))
    assert_array_equal(pi.rewards_[~mask], 0.0)
    assert_array_equal(pi.rewards_[mask], [chain_reward([x], a) for x, a in zip(*np.nonzero(mask),
                                                                             strict=True)])
    # x <= 3: finishing (0) beats any walk; x >= 4: walk to the goal as without the mask
    assert_array_equal(pi.policy_, [FINISH] * 4 + [RIGHT, RIGHT, FINISH, LEFT, LEFT, LEFT])
    v = [0.0] * 4 + [closed_form_value(abs(x - GOAL)) for x in range(4, N_POS)]
    assert_allclose(pi.theta_, v, rtol=1e-10, atol=1e-12)
    # at x = 3: 'left' costs 1 and leads to a state of value 0, 'finish' pays 0
    assert_allclose(pi.q_values_[3, [LEFT, FINISH]], [-1.0, 0.0], atol=1e-12)


def test_action_mask_changes_the_policy_only_where_it_matters():
    protos = np.arange(N_POS, dtype=float)[:, None]
    free = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=1)
    free.fit(protos, 3, chain_sampler(), chain_reward, terminal_actions=[FINISH])
    assert_array_equal(free.policy_[:4], [RIGHT] * 4)
    everything = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=1)
    everything.fit(protos, 3, chain_sampler(), chain_reward, terminal_actions=[FINISH],
                   action_mask=np.ones((N_POS, 3), dtype=int))  # 0/1 is accepted
    assert_array_equal(everything.policy_, free.policy_)
    assert_array_equal(everything.theta_, free.theta_)
    assert_array_equal(everything.q_values_, free.q_values_)
    assert everything.action_mask_.all()
    assert free.action_mask_.all() and free.action_mask_.shape == (N_POS, 3)


def test_action_mask_with_an_initial_policy():
    protos = np.arange(N_POS, dtype=float)[:, None]
    mask = blocked_right_at_3()
    start = np.full(N_POS, LEFT)
    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=1)
    pi.fit(protos, 3, chain_sampler(), chain_reward, terminal_actions=[FINISH],
           initial_policy=start, action_mask=mask)
    assert_array_equal(pi.policy_, [FINISH] * 4 + [RIGHT, RIGHT, FINISH, LEFT, LEFT, LEFT])


def test_masked_q_values_survive_save_and_load(tmp_path):
    protos = np.arange(N_POS, dtype=float)[:, None]
    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=1)
    pi.fit(protos, 3, chain_sampler(), chain_reward, terminal_actions=[FINISH],
           action_mask=blocked_right_at_3())
    loaded = NPDPPolicyIteration.load(pi.save(tmp_path / "masked"))
    assert_array_equal(loaded.q_values_, pi.q_values_)
    assert loaded.q_values_[3, RIGHT] == -np.inf
    assert_array_equal(loaded.policy(protos), pi.policy_)


def _empty_row_4():
    mask = blocked_right_at_3()
    mask[4] = False
    return mask


@pytest.mark.parametrize(
    ("make_mask", "initial", "match"),
    [
        (lambda: np.ones((N_POS, 2), dtype=bool), None, "action_mask"),  # wrong shape
        (lambda: np.ones((N_POS - 1, 3), dtype=bool), None, "action_mask"),
        (_empty_row_4, None, "action_mask allows no action at prototypes \\[4\\]"),
        (blocked_right_at_3, np.full(N_POS, RIGHT), "initial_policy"),  # right at 3
    ],
)
def test_bad_action_mask(make_mask, initial, match):
    protos = np.arange(N_POS, dtype=float)[:, None]
    calls = []
    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=1)
    with pytest.raises(ValueError, match=match):
        pi.fit(protos, 3, recording_sampler(calls), chain_reward, terminal_actions=[FINISH],
               initial_policy=initial, action_mask=make_mask())
    assert calls == []  # refused before any sampling
    assert not hasattr(pi, "policy_")


# ---------------------------------------------------------------------- per-sample rewards

SPREAD = np.array([-1.5, -0.5, 0.5, 1.5])  # zero mean


def reward_sampler():
    """The chain, each of the samples with its own reward (mean: chain_reward)."""
    m = len(SPREAD)

    def sampler(state, action, rng):
        nxt = chain_sampler(m=m)(state, action, rng)
        r = chain_reward(state, action) + SPREAD * (state[0] + 1.0)
        return nxt, np.zeros(m, dtype=bool), r

    return sampler


def test_sampler_rewards_mean_is_the_expected_reward():
    protos = np.arange(N_POS, dtype=float)[:, None]
    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=len(SPREAD))
    pi.fit(protos, ["left", "right", "finish"], reward_sampler(), terminal_actions=["finish"],
           initial_policy=np.zeros(N_POS, dtype=int))
    expected = np.array([[chain_reward([x], a) for a in range(3)] for x in range(N_POS)])
    assert_allclose(pi.rewards_, expected, atol=1e-12)
    assert_array_equal(pi.policy_, [optimal_action(x) for x in range(N_POS)])
    assert_allclose(pi.theta_, [closed_form_value(abs(x - GOAL)) for x in range(N_POS)],
                    rtol=1e-10)
    # the same fit as with the reward function
    ref = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=len(SPREAD))
    ref.fit(protos, ["left", "right", "finish"], chain_sampler(m=len(SPREAD)), chain_reward,
            terminal_actions=["finish"], initial_policy=np.zeros(N_POS, dtype=int))
    assert_array_equal(pi.policy_, ref.policy_)
    assert_allclose(pi.theta_, ref.theta_, rtol=1e-12)


def test_sampler_rewards_take_precedence_over_the_reward_function():
    protos = np.arange(N_POS, dtype=float)[:, None]

    def sampler(state, action, rng):
        return state[None].repeat(2, 0), np.ones(2, dtype=bool), np.array([1.0, 4.0])

    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=2)
    pi.fit(protos, 2, sampler, lambda s, a: 100.0)
    assert_array_equal(pi.rewards_, np.full((N_POS, 2), 2.5))
    assert_allclose(pi.theta_, 2.5)  # every transition ends the trial


@pytest.mark.parametrize(
    ("out", "match"),
    [
        ((np.zeros((2, 1)), np.zeros(2, dtype=bool)), "reward is None"),  # no rewards anywhere
        ((np.zeros((2, 1)), np.zeros(2, dtype=bool), np.zeros(3)), "rewards"),  # wrong length
        ((np.zeros((2, 1)), np.zeros(2, dtype=bool), np.array([0.0, np.nan])), "rewards"),
        ((np.zeros((2, 1)), np.zeros(2, dtype=bool), np.zeros(2), 0), "sampler"),  # 4 items
    ],
)
def test_sampler_reward_errors(out, match):
    protos = np.arange(N_POS, dtype=float)[:, None]
    pi = NPDPPolicyIteration(1.0, GAMMA, discrete_dims=[0], n_samples=2)
    with pytest.raises(ValueError, match=match):
        pi.fit(protos, 2, lambda s, a, rng: out)
