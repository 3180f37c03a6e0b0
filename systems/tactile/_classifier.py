"""``TactileClassifier``: names the material under the tactile pin from its vibration alone.

Ports (``docs/ports.md``): input ``vibration.window`` (N samples, the newest last); outputs
``material.label`` (1: index into the model's ``classes_``, -1 before the first decision and while
the pin is silent) and ``material.scores`` (n_classes, summing to 1; uniform before a decision).

The learned pipeline (codebook, standardisation, projection, 1-NN training set) is loaded from a
:class:`models.tactile.MaterialClassifier` npz; it is read-only, so it lives on the
system. All mutable values live in the Context's discrete state
``[word counts (n_words), label (1), scores (n_classes)]``, updated by a periodic event: each event
adds the codebook-word counts of the current window's segments to the counts of the stroke so far
(``accumulate=True``) and classifies the accumulated histogram. With a one-segment window and
``period`` = the model's segment hop (``segment_duration - overlap``) the accumulated counts are
exactly those of the learning pipeline's overlapping segments (``diagrams.tactile``
does this); with ``period = N / fs`` consecutive windows do not overlap. A window whose RMS is
at most ``min_rms`` ends the stroke: the counts are cleared and the label returns to -1.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from models.tactile import MaterialClassifier

__all__ = ["TactileClassifier"]


class TactileClassifier(LeafSystem):
    """Periodic touch-only material classification (the 1-NN branch of Algorithm 6 of [1]_).

    Parameters
    ----------
    model : MaterialClassifier or path
        A fitted classifier, or the npz written by ``MaterialClassifier.save``.
    window_size : int
        N, the length of the ``vibration.window`` input: at least one segment of the model
        (``segment_duration * fs`` samples).
    period : float
        Seconds between classifications.
    offset : float
        Time (s) of the first classification (e.g. one window after the pin starts sliding, so
        the press transient is not classified); default 0.
    accumulate : bool
        Classify the histogram of the whole stroke so far (True) or of the current window only.
    min_rms : float
        A window with RMS <= this is silence (no stroke).
    name : str
        System name.

    References
    ----------
    .. [1] O. Kroemer, "Learning to Manipulate with Multi-Phase Models and Contact
       Distributions", PhD thesis, TU Darmstadt, 2015. Chapter 6.

    Examples
    --------
    A classifier of two synthetic "materials" (100 Hz and 400 Hz vibrations), fed a constant
    window of the second:

    >>> import numpy as np
    >>> from pydrake.systems.analysis import Simulator
    >>> from pydrake.systems.framework import DiagramBuilder
    >>> from pydrake.systems.primitives import ConstantVectorSource
    >>> from models.tactile import MaterialClassifier
    >>> from systems.tactile import TactileClassifier
    >>> fs, rng = 5000.0, np.random.default_rng(0)
    >>> t = np.arange(1000) / fs
    >>> strokes = [np.sin(2 * np.pi * f * t) + 0.1 * rng.standard_normal(t.size)
    ...            for f in (100.0, 400.0) for _ in range(3)]
    >>> model = MaterialClassifier(fs, method="naive", n_words=4, random_state=0).fit(
    ...     strokes, [0, 0, 0, 1, 1, 1])
    >>> builder = DiagramBuilder()
    >>> classifier = builder.AddSystem(TactileClassifier(model, window_size=250, period=0.05))
    >>> window = builder.AddSystem(ConstantVectorSource(np.sin(2 * np.pi * 400.0 * t[:250])))
    >>> builder.Connect(window.get_output_port(), classifier.GetInputPort("vibration.window"))
    >>> simulator = Simulator(builder.Build())
    >>> _ = simulator.AdvanceTo(0.01)  # the decision at t = 0 has run
    >>> context = classifier.GetMyContextFromRoot(simulator.get_context())
    >>> label = classifier.GetOutputPort("material.label").Eval(context)[0]
    >>> int(label), classifier.classes.tolist()
    (1, [0, 1])
    """

    def __init__(self, model: MaterialClassifier | str | Path, window_size: int,
                 period: float = 0.1, accumulate: bool = True, min_rms: float = 0.0,
                 name: str = "tactile_classifier", offset: float = 0.0) -> None:
        super().__init__()
        if not isinstance(model, MaterialClassifier):
            model = MaterialClassifier.load(model)
        model._check_fitted()
        seg = int(round(model.bag_.segment_duration * model.bag_.fs))
        if int(window_size) < seg:
            raise ValueError(f"window_size must be >= {seg} samples (one segment of "
                             f"{model.bag_.segment_duration} s at {model.bag_.fs} Hz), "
                             f"got {window_size}")
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        if not (np.isfinite(offset) and offset >= 0):
            raise ValueError(f"offset must be a finite time >= 0, got {offset}")
        self._model = model
        self._n_words = model.bag_.codebook_.shape[0]
        self._n_classes = len(model.classes_)
        self._accumulate = bool(accumulate)
        self._min_rms = float(min_rms)
        init = np.concatenate([np.zeros(self._n_words), [-1.0],
                               np.full(self._n_classes, 1.0 / self._n_classes)])
        self._state = self.DeclareDiscreteState(init)
        self._window = self.DeclareVectorInputPort("vibration.window", int(window_size))
        self.DeclarePeriodicDiscreteUpdateEvent(period, float(offset), self._update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("material.label", 1, self._calc_label,
                                     prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("material.scores", self._n_classes, self._calc_scores,
                                     prerequisites_of_calc=ticket)
        self.set_name(name)

    @property
    def classes(self) -> np.ndarray:
        """The material labels the ``material.label`` index refers to."""
        return self._model.classes_

    def word_counts(self, context: Context) -> np.ndarray:
        """The word counts (n_words,) accumulated in ``context`` (this system's Context)."""
        return context.get_discrete_state(self._state).get_value()[: self._n_words].copy()

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        x = self._window.Eval(context)
        state = discrete_state.get_mutable_vector(self._state)
        values = context.get_discrete_state(self._state).CopyToVector()
        nw, nc = self._n_words, self._n_classes
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{self.get_name()}: vibration.window contains NaN or inf")
        if np.sqrt(np.mean(x * x)) <= self._min_rms:
            values[:nw] = 0.0
            values[nw] = -1.0
            values[nw + 1:] = 1.0 / nc
            state.SetFromVector(values)
            return
        counts = self._model.word_counts(x)
        if self._accumulate:
            counts = counts + values[:nw]
        scores = self._model.scores_from_histograms((counts / counts.sum())[None, :])[0]
        values[:nw] = counts
        values[nw] = float(np.argmax(scores))
        values[nw + 1:] = scores
        state.SetFromVector(values)

    def _calc_label(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, context.get_discrete_state(self._state).GetAtIndex(self._n_words))

    def _calc_scores(self, context: Context, output: BasicVector) -> None:
        v = context.get_discrete_state(self._state).value()
        output.SetFromVector(v[self._n_words + 1:])
