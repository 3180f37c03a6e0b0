"""NpdpSequencer in a Drake diagram with a toy multi-phase chain whose optimum is known."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import DiscreteTimeDelay, LogVectorOutput

from models.npdp import NPDPPolicyIteration
from systems.sequencing import NpdpSequencer

N_POS, GOAL, GRASP_AT, GAMMA, PRIZE = 8, 6, 2, 0.9, 20.0
NAMES = ["left", "right", "grasp", "finish"]
LEFT, RIGHT, GRASP, FINISH = range(4)
DURATION, DT = 0.2, 0.005


def effect(x, phase, action):
    """Deterministic effect of a primitive on (position, phase)."""
    if action == GRASP:
        return x, (1 if x == GRASP_AT else phase)
    step = {LEFT: -1, RIGHT: 1, FINISH: 0}[action]
    return int(np.clip(x + step, 0, N_POS - 1)), phase


def fit_policy():
    """Phase 0 (free hand) until 'grasp' at x = 2; 'finish' pays only in phase 1 at x = 6."""

    def sampler(state, action, rng):
        x, ph = effect(int(state[0]), int(state[1]), action)
        return np.array([[float(x), float(ph)]])

    def reward(state, action):
        if action == FINISH:
            return PRIZE if (state[0] == GOAL and state[1] == 1) else 0.0
        return -1.0

    protos = np.array([[x, p] for p in (0.0, 1.0) for x in range(N_POS)])
    pi = NPDPPolicyIteration(0.2, GAMMA, discrete_dims=[1], n_samples=1)
    return pi.fit(protos, NAMES, sampler, reward, terminal_actions=["finish"])


class ToyChain(LeafSystem):
    """Runs the primitive named by the sequencer for DURATION seconds, moving x linearly.

    Discrete state: [x, phase, active, t_start, last_trigger, index, x_start, n_started,
    n_completed, n_started_while_active].
    """

    def __init__(self, x0=0, phase0=0):
        super().__init__()
        self.idx_in = self.DeclareVectorInputPort("primitive.index", 1)
        self.trig_in = self.DeclareVectorInputPort("primitive.trigger", 1)
        self.s = self.DeclareDiscreteState([x0, phase0, 0, 0, 0, -1, x0, 0, 0, 0])
        self.DeclarePeriodicDiscreteUpdateEvent(DT, 0.0, self.step)
        self.DeclareVectorOutputPort("features", 1, self.features,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("phase.belief", 2, self.belief,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("primitive.done", 1, self.done,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("toy.state", 10, self.raw,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.set_name("toy_chain")

    def step(self, context, discrete_state):
        v = context.get_discrete_state(self.s).CopyToVector()
        x, ph, active, t0, last, idx, xs = v[:7]
        t = context.get_time()
        trig = self.trig_in.Eval(context)[0]
        if trig != last:
            if active:
                v[9] += 1
            v[2], v[3], v[4], v[5], v[6] = 1, t, trig, self.idx_in.Eval(context)[0], x
            v[7] += 1
        elif active:
            xe, pe = effect(int(xs), int(ph), int(idx))
            frac = min(1.0, (t - t0) / DURATION)
            v[0] = xs + frac * (xe - xs)
            if frac >= 1.0:
                v[0], v[1], v[2] = xe, pe, 0
                v[8] += 1
        discrete_state.set_value(self.s, v)

    def _v(self, context):
        return context.get_discrete_state(self.s).CopyToVector()

    def features(self, context, out: BasicVector):
        out.SetAtIndex(0, self._v(context)[0])

    def belief(self, context, out: BasicVector):
        b = np.zeros(2)
        b[int(self._v(context)[1])] = 1.0
        out.SetFromVector(b)

    def done(self, context, out: BasicVector):
        out.SetAtIndex(0, 1.0 - self._v(context)[2])

    def raw(self, context, out: BasicVector):
        out.SetFromVector(self._v(context))


def build(policy_or_path, x0=0, period=0.01, log_period=DT, belief_lag_steps=0, **kwargs):
    """The sequencer in closed loop with the toy chain; the belief optionally lags the phase by
    ``belief_lag_steps`` toy steps (as a phase estimator's would)."""
    b = DiagramBuilder()
    seq = b.AddSystem(NpdpSequencer(policy_or_path, n_features=1, n_phases=2, period=period,
                                    **kwargs))
    toy = b.AddSystem(ToyChain(x0))
    b.Connect(seq.GetOutputPort("primitive.index"), toy.GetInputPort("primitive.index"))
    b.Connect(seq.GetOutputPort("primitive.trigger"), toy.GetInputPort("primitive.trigger"))
    for port in ("features", "primitive.done"):
        b.Connect(toy.GetOutputPort(port), seq.GetInputPort(port))
    if belief_lag_steps:
        lag = b.AddSystem(DiscreteTimeDelay(DT, belief_lag_steps, 2))
        lag.set_name("belief_lag")
        b.Connect(toy.GetOutputPort("phase.belief"), lag.get_input_port())
        b.Connect(lag.get_output_port(), seq.GetInputPort("phase.belief"))
    else:
        b.Connect(toy.GetOutputPort("phase.belief"), seq.GetInputPort("phase.belief"))
    idx_log = LogVectorOutput(seq.GetOutputPort("primitive.index"), b, publish_period=log_period)
    trig_log = LogVectorOutput(seq.GetOutputPort("primitive.trigger"), b,
                               publish_period=log_period)
    toy_log = LogVectorOutput(toy.GetOutputPort("toy.state"), b, publish_period=DT)
    fin_log = LogVectorOutput(seq.GetOutputPort("trial.finished"), b, publish_period=DT)
    diagram = b.Build()
    return diagram, seq, toy, idx_log, trig_log, toy_log, fin_log


def decisions(idx_log, trig_log, context):
    idx = idx_log.FindLog(context).data()[0]
    trig = trig_log.FindLog(context).data()[0]
    change = np.flatnonzero(np.diff(np.concatenate([[0.0], trig])) != 0)
    return idx[change].astype(int).tolist(), trig


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    return fit_policy().save(tmp_path_factory.mktemp("npdp") / "toy_policy")


@pytest.mark.parametrize(("x0", "expected"), [
    (0, [RIGHT, RIGHT, GRASP] + [RIGHT] * 4 + [FINISH]),
    (5, [LEFT, LEFT, LEFT, GRASP] + [RIGHT] * 4 + [FINISH]),
])
def test_sequencer_runs_the_optimal_sequence(policy_file, x0, expected):
    diagram, seq, toy, idx_log, trig_log, toy_log, fin_log = build(policy_file, x0=x0)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    # before any event the index is -1 and the trigger 0
    seq_ctx = seq.GetMyContextFromRoot(ctx)
    assert seq.GetOutputPort("primitive.index").Eval(seq_ctx)[0] == -1
    assert seq.GetOutputPort("primitive.name").Eval(seq_ctx) == ""
    sim.AdvanceTo(DURATION * (len(expected) + 3))
    seq_ctx = seq.GetMyContextFromRoot(ctx)
    got, trig = decisions(idx_log, trig_log, ctx)
    assert got == expected
    assert trig[-1] == len(expected)
    st = seq.get_sequencer_state(seq_ctx)
    assert st.finished and st.index == FINISH
    assert seq.GetOutputPort("primitive.name").Eval(seq_ctx) == "finish"
    assert_allclose(np.sum(seq.GetOutputPort("primitive.probabilities").Eval(seq_ctx)), 1.0)
    v = toy_log.FindLog(ctx).data()[:, -1]
    assert_allclose(v[:2], [GOAL, 1])  # the task was done at the goal, in phase 1
    assert st.phase == 1
    # trial.finished rises at the first tick after the terminal primitive completed
    finished = fin_log.FindLog(ctx).data()[0]
    toy_times = toy_log.FindLog(ctx).sample_times()
    t_done = toy_times[np.argmax(toy_log.FindLog(ctx).data()[8] == len(expected))]
    t_fin = fin_log.FindLog(ctx).sample_times()[np.argmax(finished == 1.0)]
    assert set(np.unique(finished)) == {0.0, 1.0} and np.all(np.diff(finished) >= 0)
    assert t_done <= t_fin <= t_done + 0.01 + 1e-9
    # every primitive ran to completion; none was replaced while running
    assert v[7] == len(expected) and v[8] == len(expected) and v[9] == 0


def test_never_redecides_mid_primitive(policy_file):
    """With a decision tick 20x faster than a primitive, decisions still wait for done."""
    diagram, seq, toy, idx_log, trig_log, toy_log, _ = build(policy_file, x0=1, period=DT)
    sim = Simulator(diagram)
    sim.AdvanceTo(0.9)
    ctx = sim.get_context()
    trig = trig_log.FindLog(ctx).data()[0]
    times = trig_log.FindLog(ctx).sample_times()
    changes = times[np.flatnonzero(np.diff(trig) != 0) + 1]
    # successive decisions are at least one primitive duration apart
    assert len(changes) >= 3
    assert np.all(np.diff(changes) >= DURATION - 1e-9)
    v = toy_log.FindLog(ctx).data()
    assert v[9, -1] == 0


def test_sequencer_belief_mode_and_properties(policy_file):
    seq = NpdpSequencer(policy_file, n_features=1, n_phases=2, phase_mode="belief")
    assert seq.primitive_names == NAMES
    assert seq.get_name() == "npdp_sequencer"
    # a confident belief reproduces the most likely phase's action
    assert_array_equal(np.argmax(seq.action_probabilities([2.0], [1.0, 0.0])), GRASP)
    assert_array_equal(np.argmax(seq.action_probabilities([2.0], [0.0, 1.0])), RIGHT)
    p = seq.action_probabilities([2.0], [0.5, 0.5])
    assert_allclose(p[[GRASP, RIGHT]], [0.5, 0.5], atol=1e-4)  # kernel tails at distance 1


@pytest.mark.parametrize("phase_mode", ["most_likely", "belief"])
@pytest.mark.parametrize(
    ("features", "belief", "match"),
    [([np.nan], [1.0, 0.0], "features"), ([2.0], [np.nan, 0.5], "phase.belief"),
     ([2.0, 1.0], [1.0, 0.0], "features"), ([2.0], [1.0], "phase.belief")],
)
def test_bad_decision_inputs_raise_naming_the_port(policy_file, phase_mode, features, belief,
                                                   match):
    seq = NpdpSequencer(policy_file, n_features=1, n_phases=2, phase_mode=phase_mode)
    with pytest.raises(ValueError, match=match):
        seq.action_probabilities(features, belief)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"n_features": 2}, "n_features"), ({"n_phases": 0}, "n_phases"),
     ({"period": 0.0}, "period"), ({"phase_mode": "soft"}, "phase_mode")],
)
def test_bad_construction(policy_file, kwargs, match):
    params = {"n_features": 1, "n_phases": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        NpdpSequencer(policy_file, **params)


OPTIMAL_FROM_0 = [RIGHT, RIGHT, GRASP] + [RIGHT] * 4 + [FINISH]


def test_settle_time_waits_for_a_lagging_phase_belief(policy_file):
    """The belief lags the phase by 30 ms: deciding at once re-grasps on the stale phase 0;
    with settle_time = 50 ms every decision sees the outcome of the primitive that just ended."""
    for settle, expected in ((0.0, [RIGHT, RIGHT, GRASP, GRASP] + OPTIMAL_FROM_0[3:]),
                             (0.05, OPTIMAL_FROM_0)):  # fmt: skip
        diagram, seq, toy, idx_log, trig_log, toy_log, fin_log = build(
            policy_file, belief_lag_steps=6, settle_time=settle)
        sim = Simulator(diagram)
        sim.AdvanceTo((DURATION + settle + 0.02) * (len(expected) + 2))
        ctx = sim.get_context()
        got, _ = decisions(idx_log, trig_log, ctx)
        assert got == expected, settle
        assert fin_log.FindLog(ctx).data()[0, -1] == 1.0
    # decision times: the first at t = settle_time, then settle_time after each completion
    trig = trig_log.FindLog(ctx)
    t_decide = trig.sample_times()[np.flatnonzero(np.diff(np.concatenate([[0.0],
                                                                          trig.data()[0]])))]
    toy = toy_log.FindLog(ctx)
    completed = toy.data()[8]
    t_complete = toy.sample_times()[np.flatnonzero(np.diff(completed)) + 1]
    # (a logged sample at t holds the value before the updates at t: one log period late)
    assert_allclose(t_decide[0], 0.05 + DT, atol=1e-9)
    assert len(t_complete) == len(expected)
    waited = t_decide[1:] - t_complete[:-1]
    assert np.all(waited >= 0.05 - 1e-9) and np.all(waited <= 0.05 + 0.01 + 1e-9)


def test_index_log_at_10_ms_shows_every_decision(policy_file):
    diagram, seq, toy, idx_log, trig_log, toy_log, _ = build(policy_file, log_period=0.01,
                                                             settle_time=0.02)
    sim = Simulator(diagram)
    sim.AdvanceTo(2.5)
    ctx = sim.get_context()
    got, trig = decisions(idx_log, trig_log, ctx)
    assert got == OPTIMAL_FROM_0
    assert trig[-1] == len(OPTIMAL_FROM_0)
    idx = idx_log.FindLog(ctx).data()[0]
    runs = idx[np.concatenate([[True], np.diff(idx) != 0])].astype(int).tolist()
    assert runs == [-1, RIGHT, GRASP, RIGHT, FINISH]  # each change of index is sampled


def test_most_likely_phase_without_prototypes_falls_back(policy_file):
    """The policy knows phases 0 and 1; a three-phase belief most confident in phase 2 uses the
    most likely phase the policy has prototypes for."""
    seq = NpdpSequencer(policy_file, n_features=1, n_phases=3)
    assert seq.decision_phase([0.1, 0.3, 0.6]) == 1
    assert seq.decision_phase([0.35, 0.05, 0.6]) == 0
    assert seq.decision_phase([0.5, 0.5, 0.0]) == 0  # a tie: the lower phase, as argmax
    assert_array_equal(seq.action_probabilities([2.0], [0.1, 0.3, 0.6]),
                       seq.action_probabilities([2.0], [0.0, 1.0, 0.0]))
    assert np.argmax(seq.action_probabilities([2.0], [0.1, 0.3, 0.6])) == RIGHT
    assert np.argmax(seq.action_probabilities([2.0], [0.35, 0.05, 0.6])) == GRASP

    def sampler(state, action, rng):
        return np.array([[float(np.clip(state[0] + (action == RIGHT) - (action == LEFT), 0,
                                        N_POS - 1)), 1.0]])  # fmt: skip

    only_1 = NPDPPolicyIteration(0.2, GAMMA, discrete_dims=[1], n_samples=1).fit(
        np.array([[x, 1.0] for x in range(N_POS)]), NAMES, sampler,
        lambda s, a: PRIZE if (a == FINISH and s[0] == GOAL) else -1.0,
        terminal_actions=["finish"])
    seq = NpdpSequencer(only_1, n_features=1, n_phases=1)
    with pytest.raises(ValueError, match=r"no prototype in any of the 1 phases.*\[1\]"):
        seq.action_probabilities([2.0], [1.0])
    assert NpdpSequencer(only_1, n_features=1, n_phases=2).decision_phase([0.9, 0.1]) == 1


def test_bad_settle_time(policy_file):
    for bad in (-0.1, np.inf, np.nan):
        with pytest.raises(ValueError, match="settle_time"):
            NpdpSequencer(policy_file, n_features=1, n_phases=2, settle_time=bad)
    seq = NpdpSequencer(policy_file, n_features=1, n_phases=2, settle_time=0.2)
    assert seq.settle_time == 0.2
