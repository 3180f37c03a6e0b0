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
