"""TactileClassifier in a Drake diagram fed by recorded (synthetic) vibration strokes."""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from models.tactile import MaterialClassifier, make_materials_dataset
from systems.tactile import TactileClassifier

FS = 5000.0
WINDOW_S = 0.25
N = int(WINDOW_S * FS)


class RecordedWindowSource(LeafSystem):
    """Plays a recorded signal: ``vibration.window`` holds the N samples up to the current time."""

    def __init__(self, signal: np.ndarray, fs: float, window_size: int) -> None:
        super().__init__()
        self._signal = np.concatenate([np.zeros(window_size), np.asarray(signal, float)])
        self._fs = fs
        self._n = window_size
        self.DeclareVectorOutputPort("vibration.window", window_size, self._calc)
        self.set_name("recorded_window_source")

    def _calc(self, context: Context, output: BasicVector) -> None:
        end = self._n + int(np.floor(context.get_time() * self._fs + 1e-9))
        end = min(end, len(self._signal))
        output.SetFromVector(self._signal[end - self._n:end])


@pytest.fixture(scope="module")
def data_and_model(tmp_path_factory):
    # Small synthetic set: 6 distinct materials, 8 surfaces, motor hum at half the texture level.
    ds = make_materials_dataset(n_materials=6, n_surfaces=8, n_regions=8, n_similar=0,
                                hum_level=0.5, duration=2.0, image_shape=(96, 96),
                                random_state=2)
    learn = ds["stroke_region"] < 5  # regions 5..7 of every surface are never used for learning
    clf = MaterialClassifier(fs=FS, method="umca", n_components=5, n_words=64, random_state=0)
    clf.fit(ds["tactile_signals"][learn], ds["stroke_material"][learn], ds["images"],
            ds["image_material"])
    path = tmp_path_factory.mktemp("tactile") / "material_classifier.npz"
    clf.save(path)
    return ds, learn, clf, path


def test_classifier_names_material_of_unseen_regions_in_a_diagram(data_and_model):
    ds, learn, clf, path = data_and_model
    test = np.flatnonzero(~learn)
    gap = np.zeros(int(0.5 * FS))
    strokes = [ds["tactile_signals"][i] for i in test]
    signal = np.concatenate([np.concatenate([s, gap]) for s in strokes])
    builder = DiagramBuilder()
    src = builder.AddSystem(RecordedWindowSource(signal, FS, N))
    cls = builder.AddSystem(TactileClassifier(path, window_size=N, period=WINDOW_S))
    builder.Connect(src.get_output_port(), cls.GetInputPort("vibration.window"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = cls.GetMyContextFromRoot(sim.get_mutable_context())
    assert cls.GetOutputPort("material.label").Eval(ctx)[0] == -1
    stroke_len = len(strokes[0]) / FS
    labels, mid_scores = [], None
    for k in range(len(strokes)):
        t0 = k * (stroke_len + len(gap) / FS)
        sim.AdvanceTo(t0 + stroke_len / 2)
        if k == 0:
            mid_scores = cls.GetOutputPort("material.scores").Eval(ctx).copy()
        sim.AdvanceTo(t0 + stroke_len)  # the last window of the stroke has been classified
        labels.append(int(cls.GetOutputPort("material.label").Eval(ctx)[0]))
        sim.AdvanceTo(t0 + stroke_len + 0.45)  # silence: the stroke is over
        assert cls.GetOutputPort("material.label").Eval(ctx)[0] == -1
    truth = ds["stroke_material"][test]
    names = cls.classes[np.array(labels)]
    accuracy = np.mean(names == truth)
    assert accuracy >= 0.9, accuracy
    assert_allclose(mid_scores.sum(), 1.0)
    assert mid_scores.shape == (len(clf.classes_),)
    # The diagram's final decision equals the offline classifier's on the whole stroke.
    offline = clf.predict(strokes)
    assert np.mean(offline == names) >= 0.95


def test_window_only_mode_and_bad_arguments(data_and_model):
    ds, learn, clf, path = data_and_model
    sys_ = TactileClassifier(clf, window_size=N, period=WINDOW_S, accumulate=False)
    i = int(np.flatnonzero(~learn)[0])
    window = ds["tactile_signals"][i][:N].astype(float)
    sim = Simulator(sys_)
    ctx = sim.get_mutable_context()
    sys_.GetInputPort("vibration.window").FixValue(ctx, window)
    sim.AdvanceTo(2.5 * WINDOW_S)  # three updates on the same window: no accumulation
    scores = sys_.GetOutputPort("material.scores").Eval(ctx)
    expected = clf.scores_from_histograms(clf.bag_.transform([window]))[0]
    assert_allclose(scores, expected, atol=1e-12)
    assert sys_.GetOutputPort("material.label").Eval(ctx)[0] == np.argmax(expected)
    with pytest.raises(ValueError, match="window_size must be >= 250"):
        TactileClassifier(clf, window_size=100)
    with pytest.raises(ValueError, match="period"):
        TactileClassifier(clf, window_size=N, period=0.0)
    bad = window.copy()
    bad[3] = np.nan
    sys_.GetInputPort("vibration.window").FixValue(ctx, bad)
    with pytest.raises(ValueError, match="NaN"):
        sim.AdvanceTo(4 * WINDOW_S)


def test_offset_delays_the_first_decision(data_and_model):
    ds, learn, clf, _ = data_and_model
    sys_ = TactileClassifier(clf, window_size=N, period=WINDOW_S, offset=0.3)
    window = ds["tactile_signals"][int(np.flatnonzero(~learn)[0])][:N].astype(float)
    sim = Simulator(sys_)
    ctx = sim.get_mutable_context()
    sys_.GetInputPort("vibration.window").FixValue(ctx, window)
    sim.AdvanceTo(0.29)  # events at 0.3, 0.55, ...: none yet
    assert sys_.GetOutputPort("material.label").Eval(ctx)[0] == -1
    assert_allclose(sys_.GetOutputPort("material.scores").Eval(ctx), 1.0 / len(clf.classes_))
    sim.AdvanceTo(0.31)
    expected = clf.scores_from_histograms(clf.bag_.transform([window]))[0]
    assert_allclose(sys_.GetOutputPort("material.scores").Eval(ctx), expected, atol=1e-12)
    for bad in (-0.1, np.nan):
        with pytest.raises(ValueError, match="offset"):
            TactileClassifier(clf, window_size=N, offset=bad)
