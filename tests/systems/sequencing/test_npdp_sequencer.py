"""NpdpSequencer in a Drake diagram with a toy multi-phase chain whose optimum is known."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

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


def build(policy_or_path, x0=0, period=0.01, **kwargs):
    b = DiagramBuilder()
    seq = b.AddSystem(NpdpSequencer(policy_or_path, n_features=1, n_phases=2, period=period,
                                    **kwargs))
    toy = b.AddSystem(ToyChain(x0))
    b.Connect(seq.GetOutputPort("primitive.index"), toy.GetInputPort("primitive.index"))
    b.Connect(seq.GetOutputPort("primitive.trigger"), toy.GetInputPort("primitive.trigger"))
    for port in ("features", "phase.belief", "primitive.done"):
        b.Connect(toy.GetOutputPort(port), seq.GetInputPort(port))
    idx_log = LogVectorOutput(seq.GetOutputPort("primitive.index"), b, publish_period=DT)
    trig_log = LogVectorOutput(seq.GetOutputPort("primitive.trigger"), b, publish_period=DT)
    toy_log = LogVectorOutput(toy.GetOutputPort("toy.state"), b, publish_period=DT)
    diagram = b.Build()
    return diagram, seq, toy, idx_log, trig_log, toy_log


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
    diagram, seq, toy, idx_log, trig_log, toy_log = build(policy_file, x0=x0)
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
    # every primitive ran to completion; none was replaced while running
    assert v[7] == len(expected) and v[8] == len(expected) and v[9] == 0


def test_never_redecides_mid_primitive(policy_file):
    """With a decision tick 20x faster than a primitive, decisions still wait for done."""
    diagram, seq, toy, idx_log, trig_log, toy_log = build(policy_file, x0=1, period=DT)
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
