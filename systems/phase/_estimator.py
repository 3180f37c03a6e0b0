"""PhaseEstimator: online STARHMM phase filtering ([1]_) as a Drake LeafSystem.

Ports (docs/ports.md): inputs ``state`` (ds), ``action`` (da) and, only if the model was fit
with separate features, ``features`` (df); outputs ``phase.belief`` (K) and
``phase.most_likely`` (1, the arg-max phase index as a float).

Timing: one forward-filter step per periodic discrete update (period ``period`` s) from
``start_time`` (default 0) on. The event is on the grid ``k period`` of the other control-rate
systems (offset 0; the updates before ``start_time`` change nothing): an offset event's times,
``start_time + k period`` in floating point, can miss that grid by a rounding error, and the
simulator then handles it as a separate step, before or after the plant's step at that time.
The update at ``t_k`` reads ``s_k``, ``a_k`` (and ``f_k``); with the values stored at the
previous update it computes

    b_k(j) ~ N(s_k; A_j s_{k-1} + B_j a_{k-1} + c_j, Sigma_j) sum_i b_{k-1}(i) T(i, j | f_{k-1})

exactly as row k of :meth:`models.phase.STARHMM.filter` on the sampled sequence. The
first update after context creation or :meth:`PhaseEstimator.reset` stores the inputs and
weighs the initial belief (``startprob_`` or the one given) by the first state's emission
through the model's level columns (none: the belief is kept), i.e. it yields row 0.

All mutable state lives in the Context (one discrete-state vector):
``[log_belief (K), previous state (ds), previous action (da), previous features (df), started]``.
A new episode: call ``estimator.reset(context_of_estimator)`` (optionally with a belief), or
create a fresh context; the next update restarts the filter.

References
----------
.. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact Distributions",
   PhD thesis, TU Darmstadt, 2015. Chapter 4.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from models.phase import STARHMM, OnlinePhaseFilter
from models.validation import check_array, check_positive

__all__ = ["PhaseEstimator"]


class PhaseEstimator(LeafSystem):
    """Causal STARHMM phase filter, one step per periodic discrete update.

    Parameters
    ----------
    model : STARHMM
        Fitted phase model (not modified).
    period : float
        Update period in seconds (the sampling period of the sequences the model was fit on).
    initial_belief : array_like, shape (K,), optional
        Belief at the start of an episode; default ``model.startprob_``.
    start_time : float
        Time of the first update (s; >= 0, a multiple of ``period`` in the usual use): e.g. one
        period when the state's first sample is not valid (``models.phase.FIRST_SAMPLE``).
    name : str
        System name.

    Examples
    --------
    A two-phase model of a 1-D state that rises, then falls once above 1; the belief after the
    last update of a sampled episode is the last row of the offline filter:

    >>> import numpy as np
    >>> from pydrake.systems.analysis import Simulator
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from pydrake.systems.primitives import TrajectorySource
    >>> from pydrake.trajectories import PiecewisePolynomial
    >>> from models.phase import STARHMM
    >>> from systems.phase import PhaseEstimator
    >>> rng = np.random.default_rng(0)
    >>> def episode():
    ...     s = [0.0]
    ...     for _ in range(59):
    ...         s.append(s[-1] + (0.05 if s[-1] < 1.0 else -0.02) + rng.normal(0, 0.005))
    ...     return np.array(s)[:, None], np.zeros((60, 1))
    >>> episodes = [episode() for _ in range(4)]
    >>> model = STARHMM(2, n_restarts=1, max_iter=30, random_state=0).fit(episodes)
    >>> states, actions = episodes[0]
    >>> period = 0.01
    >>> times = period * np.arange(len(states))
    >>> builder = DiagramBuilder()
    >>> estimator = builder.AddSystem(PhaseEstimator(model, period))
    >>> for name, values in (("state", states), ("action", actions)):
    ...     source = builder.AddSystem(
    ...         TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, values.T)))
    ...     builder.Connect(source.get_output_port(), estimator.GetInputPort(name))
    >>> simulator = Simulator(builder.Build())
    >>> _ = simulator.AdvanceTo(times[-1] + 0.5 * period)  # the update at times[-1] has run
    >>> context = estimator.GetMyContextFromRoot(simulator.get_context())
    >>> belief = estimator.GetOutputPort("phase.belief").Eval(context)
    >>> bool(np.allclose(belief, model.filter(states, actions)[-1]))
    True
    >>> [estimator.get_output_port(i).get_name() for i in range(estimator.num_output_ports())]
    ['phase.belief', 'phase.most_likely']
    """

    def __init__(
        self,
        model: STARHMM,
        period: float,
        *,
        initial_belief: np.ndarray | None = None,
        start_time: float = 0.0,
        name: str = "phase_estimator",
    ) -> None:
        super().__init__()
        self._filter = OnlinePhaseFilter(model)
        f = self._filter
        self._period = float(check_positive(period, "period"))
        k, ds, da, df = f.n_phases, f.n_states, f.n_actions, f.n_features
        self._slices = {
            "log_belief": slice(0, k), "state": slice(k, k + ds),
            "action": slice(k + ds, k + ds + da), "features": slice(k + ds + da, k + ds + da + df),
            "started": k + ds + da + df,
        }
        self._initial_log_belief = self._check_belief(initial_belief)
        self._state_port = self.DeclareVectorInputPort("state", ds)
        self._action_port = self.DeclareVectorInputPort("action", da)
        self._features_port = (
            self.DeclareVectorInputPort("features", df) if f.uses_features else None
        )
        x0 = np.zeros(k + ds + da + df + 1)
        x0[self._slices["log_belief"]] = self._initial_log_belief
        self._xd_index = self.DeclareDiscreteState(x0)
        if not float(start_time) >= 0.0:
            raise ValueError(f"start_time must be >= 0 s, got {start_time!r}")
        # the first update is the first grid instant at or after start_time
        self._start_time = float(start_time) - 1e-6 * self._period
        self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
        self.DeclareVectorOutputPort("phase.belief", k, self._calc_belief,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("phase.most_likely", 1, self._calc_most_likely,
                                     prerequisites_of_calc={self.xd_ticket()})
        self.set_name(name)

    @property
    def period(self) -> float:
        """Update period in seconds."""
        return self._period

    @property
    def n_phases(self) -> int:
        """Number of phases K (the size of ``phase.belief``)."""
        return self._filter.n_phases

    def _check_belief(self, belief: np.ndarray | None) -> np.ndarray:
        if belief is None:
            return self._filter.log_startprob.copy()
        b = check_array(belief, "initial_belief", shape=(self._filter.n_phases,))
        if np.any(b < 0) or abs(b.sum() - 1.0) > 1e-9:
            raise ValueError("initial_belief must be a probability vector (>= 0, sums to 1)")
        with np.errstate(divide="ignore"):
            return np.log(b)

    def reset(self, context: Context, belief: np.ndarray | None = None) -> None:
        """Start a new episode in ``context`` (this system's context).

        The next update keeps ``belief`` (default: the constructor's initial belief) and stores
        the inputs, as the first update after context creation does.
        """
        log_b = self._initial_log_belief if belief is None else self._check_belief(belief)
        x = np.zeros(context.get_discrete_state(self._xd_index).size())
        x[self._slices["log_belief"]] = log_b
        context.SetDiscreteState(self._xd_index, x)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        if context.get_time() < self._start_time:
            return  # discrete_state holds the current values: nothing changes
        sl = self._slices
        x = context.get_discrete_state(self._xd_index).value()
        s = self._state_port.Eval(context)
        a = self._action_port.Eval(context)
        f = self._features_port.Eval(context) if self._features_port is not None else None
        new = x.copy()
        if x[sl["started"]] > 0.5:
            prev_f = x[sl["features"]] if f is not None else None
            new[sl["log_belief"]] = self._filter.step(
                x[sl["log_belief"]], x[sl["state"]], x[sl["action"]], prev_f, s
            )
        else:
            new[sl["log_belief"]] = self._filter.first(x[sl["log_belief"]], s)
        new[sl["state"]] = s
        new[sl["action"]] = a
        if f is not None:
            new[sl["features"]] = f
        new[sl["started"]] = 1.0
        discrete_state.set_value(self._xd_index, new)

    def _log_belief(self, context: Context) -> np.ndarray:
        return context.get_discrete_state(self._xd_index).value()[self._slices["log_belief"]]

    def _calc_belief(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(np.exp(self._log_belief(context)))

    def _calc_most_likely(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(np.argmax(self._log_belief(context))))
