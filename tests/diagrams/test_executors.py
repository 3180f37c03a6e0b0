"""Scale-out on Dask: every job gives the serial result bit for bit on a 2-process LocalCluster,
a lost worker changes nothing, a failing unit is retried once and then named, and no cache is
written from a failed job.

One ``LocalCluster`` of 2 processes is shared by the module; each job runs a small instance
(2 short demonstrations, 2 one-stroke surfaces, 4 repetitions, 2 trials cut at 1.5 s); the full
``evaluate`` trials and the simulation sampler (2 start states) are slow tests (``make bench``).
"""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from diagrams.executors import (
    SerialExecutor,
    UnitError,
    describe_executor,
    make_executor,
    map_units,
    use_executor,
    worker_count,
)

# timing metadata: the only fields that may differ between two runs of the same unit
_TIMING = {"real_time_factor", "cpu_real_time_factor", "cpu_seconds", "wall_seconds"}


@pytest.fixture(scope="module")
def cluster():
    with make_executor(workers=2) as client:
        yield client


def _two_workers(client) -> list[str]:
    client.wait_for_workers(2, timeout=120)
    return sorted(client.scheduler_info(n_workers=-1)["workers"])


# --------------------------------------------------------------------------- units of the tests
def _affine(x: int, scale: float = 1.0, offset: float = 0.0) -> float:
    return scale * x + offset


def _fails_first_time(x: int, marker: str) -> tuple[int, str]:
    from diagrams.executors import _worker_name

    m = Path(marker) / f"unit_{x}"
    if x == 1 and not m.exists():
        m.write_text(_worker_name())
        raise ValueError(f"unit {x}: first attempt fails")
    return x, _worker_name()


def _always_fails(seed: int) -> None:
    raise RuntimeError(f"the simulation of seed {seed} diverged")


def _kills_its_worker_once(x: int, marker: str) -> int:
    m = Path(marker) / f"killed_{x}"
    if x == 2 and not m.exists():
        m.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return x * x


class _KillAWorkerWhenBusy(threading.Thread):
    """Kills (SIGKILL) one worker process of ``client`` once it is running a unit."""

    def __init__(self, client, delay: float = 1.0) -> None:
        super().__init__(daemon=True)
        self.client, self.delay, self.killed = client, delay, None
        self.pids = client.run(os.getpid)

    def run(self) -> None:
        deadline = time.monotonic() + 120
        try:
            while time.monotonic() < deadline and self.killed is None:
                busy = [w for w, keys in self.client.processing().items() if keys]
                if busy and busy[0] in self.pids:
                    time.sleep(self.delay)  # in the middle of the unit
                    os.kill(self.pids[busy[0]], signal.SIGKILL)
                    self.killed = busy[0]
                time.sleep(0.1)
        except Exception:  # the job ended (the client closed) before a unit ran
            return


# --------------------------------------------------------------------------- the engine
def test_serial_executor_and_choice_validation():
    with make_executor() as ex:
        assert isinstance(ex, SerialExecutor) and describe_executor(ex) == "serial"
        assert worker_count(ex) == 1
        assert ex.submit(_affine, 3, scale=2.0).result() == 6.0
    with pytest.raises(ValueError, match="workers must be >= 0"):
        with make_executor(workers=-1):
            pass
    with pytest.raises(TypeError, match="workers must be an int"):
        with make_executor(workers=2.0):
            pass
    with pytest.raises(ValueError, match="not both"):
        with make_executor(workers=2, scheduler="tcp://127.0.0.1:8786"):
            pass
    with pytest.raises(TypeError, match="distributed.Client or a concurrent.futures.Executor"):
        with use_executor(executor="tcp://127.0.0.1:8786"):
            pass


def test_any_concurrent_futures_executor_runs_units_with_the_retry(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(2) as pool:
        assert map_units(_affine, [3, 1, 2], executor=pool, shared={"offset": 1.0},
                         progress=False) == [4.0, 2.0, 3.0]
        out = map_units(_fails_first_time, [0, 1], executor=pool,
                        shared={"marker": str(tmp_path)}, progress=False)
        assert [x for x, _ in out] == [0, 1] and (tmp_path / "unit_1").exists()
        with pytest.raises(UnitError, match=r"unit 0 \(seed 4\) failed on 2 attempt"):
            map_units(_always_fails, [4], executor=pool, describe=lambda s: f"seed {s}",
                      progress=False)


def test_map_units_keeps_the_order_and_matches_serial(cluster):
    units = list(range(12))[::-1]
    expected = [2.0 * u + 0.5 for u in units]
    shared = {"scale": 2.0, "offset": 0.5}
    assert map_units(_affine, units, shared=shared, progress=False) == expected
    assert map_units(_affine, units, executor=cluster, shared=shared, progress=False) == expected
    assert describe_executor(cluster) == "dask: 2 workers"


def test_a_failed_unit_is_retried_once_on_another_worker(cluster, tmp_path):
    _two_workers(cluster)
    out = map_units(_fails_first_time, [0, 1, 2], executor=cluster,
                    shared={"marker": str(tmp_path)}, progress=False)
    assert [x for x, _ in out] == [0, 1, 2]
    first_attempt = (tmp_path / "unit_1").read_text()
    assert first_attempt.startswith("tcp://")
    assert out[1][1] != first_attempt  # the retry ran elsewhere


@pytest.mark.parametrize("where", ["serial", "cluster"])
def test_a_unit_failing_twice_is_named(cluster, where):
    executor = cluster if where == "cluster" else None
    if executor is not None:
        _two_workers(cluster)
    with pytest.raises(UnitError, match=r"demos: unit 0 \(demonstration seed 7\) failed on 2 "
                                        r"attempt") as info:
        map_units(_always_fails, [7], executor=executor,
                  describe=lambda s: f"demonstration seed {s}", progress=False, desc="demos")
    err = info.value
    assert err.unit == "demonstration seed 7" and err.index == 0
    assert len(err.attempts) == 2 and "diverged" in str(err)
    assert isinstance(err.__cause__, RuntimeError)
    if where == "cluster":
        assert err.attempts[0].split(":")[:3] != err.attempts[1].split(":")[:3]


def test_a_killed_worker_still_gives_the_complete_result(cluster, tmp_path):
    _two_workers(cluster)
    out = map_units(_kills_its_worker_once, range(5), executor=cluster,
                    shared={"marker": str(tmp_path)}, progress=False)
    assert out == [0, 1, 4, 9, 16]
    assert (tmp_path / "killed_2").exists()  # the unit did take its worker down once
    _two_workers(cluster)  # Dask replaced it


# --------------------------------------------------------------------------- demonstrations
def _short_demonstrations():
    from diagrams.bimanual import DemonstrationConfig
    from diagrams.bimanual._teacher import TeacherConfig

    # the full pipeline on a quick teacher (about 3 s simulated instead of 8.5 s)
    return DemonstrationConfig(teacher=TeacherConfig(durations=(0.4, 0.4, 0.5, 0.4, 0.3, 0.4),
                                                     hold_time=0.2))


def _assert_same_demonstrations(a: list[Path], b: list[Path]) -> None:
    from diagrams.bimanual import Demonstration

    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b, strict=True):
        da, db = Demonstration.load(pa), Demonstration.load(pb)
        assert sorted(da.arrays) == sorted(db.arrays)
        for key in da.arrays:
            assert_array_equal(da.arrays[key], db.arrays[key], err_msg=f"{pa.name}: {key}")
        strip = {k: v for k, v in da.meta.items() if k not in _TIMING}
        assert strip == {k: v for k, v in db.meta.items() if k not in _TIMING}


@pytest.mark.slow  # ~1 min; test_a_killed_worker_still_gives_the_complete_result covers it in CI
def test_demonstrations_are_bit_identical_on_a_cluster_that_loses_a_worker(cluster, tmp_path):
    from diagrams.bimanual import generate_demonstrations

    config = _short_demonstrations()
    serial = generate_demonstrations(tmp_path / "serial", n=2, seed=100, config=config,
                                     progress=False)
    _two_workers(cluster)
    killer = _KillAWorkerWhenBusy(cluster)
    killer.start()
    distributed = generate_demonstrations(tmp_path / "dask", n=2, seed=100, config=config,
                                          executor=cluster, progress=False)
    killer.join(timeout=1)
    assert killer.killed is not None, "no worker was killed mid-job"
    _assert_same_demonstrations(serial, distributed)
    assert sorted(p.name for p in (tmp_path / "dask").iterdir()) == ["demo_0100.npz",
                                                                     "demo_0101.npz"]


def test_no_cache_is_written_when_a_demonstration_fails(tmp_path):
    from diagrams.bimanual import DemonstrationConfig, cached_demonstrations

    broken = DemonstrationConfig(scenario=str(tmp_path / "no_such_scenario.yaml"))
    with pytest.raises(UnitError, match=r"demonstration seed 5"):
        cached_demonstrations(2, seed=5, config=broken, root=tmp_path / "cache",
                              progress=False)
    left = sorted(p.name for p in (tmp_path / "cache").iterdir())
    assert all(name.endswith(".lock") for name in left), left  # no set, no partial directory


# --------------------------------------------------------------------------- tactile data set
def test_tactile_dataset_is_bit_identical_on_the_cluster(cluster, tmp_path, monkeypatch):
    from diagrams.tactile import DatasetConfig, build_dataset, load_tactile_dataset

    monkeypatch.setenv("MULTIPHASE_CACHE", str(tmp_path / "cache"))
    config = DatasetConfig(materials=("ridges_2mm", "studs"), second_instances=(),
                           n_regions=1, n_passes=1, plate_size=(0.04, 0.03),
                           image_view_size=0.02,
                           stroke_length=0.015, n_images=1, image_pixels=48, seed=5)
    a, ma = load_tactile_dataset(build_dataset(config, tmp_path / "serial.npz", progress=False,
                                               force=True, workers=0))
    b, mb = load_tactile_dataset(build_dataset(config, tmp_path / "dask.npz", progress=False,
                                               force=True, executor=cluster))
    assert a["tactile_signals"].shape == (2, config.n_stroke_samples)
    assert sorted(a) == sorted(b)
    for key in a:
        assert_array_equal(a[key], b[key], err_msg=key)
    for key in ("strokes", "images", "surfaces", "config_key"):
        assert ma[key] == mb[key], key
    assert ma["cost"]["executor"] == "serial" and mb["cost"]["executor"] == "dask: 2 workers"


# --------------------------------------------------------------------------- repetitions
def test_tactile_experiment_repetitions_are_identical_on_the_cluster(cluster):
    from models.tactile import compute_features, load_materials_dataset, run_experiment

    F = compute_features(load_materials_dataset(small=True, seed=1), n_words=24, seed=1)
    kw = dict(qs=[1, 2, 4], repetitions=4, seed=3, methods=("naive", "pca", "umca"))

    def on_cluster(fn, reps):
        return map_units(fn, list(reps), executor=cluster, progress=False)

    for exp in (1, 3):
        a = run_experiment(exp, F, **kw)
        b = run_experiment(exp, F, map_fn=on_cluster, **kw)
        for m in kw["methods"]:
            assert_array_equal(a["methods"][m]["_accuracy_runs"],
                               b["methods"][m]["_accuracy_runs"])
            assert a["methods"][m]["accuracy"] == b["methods"][m]["accuracy"]
        if exp == 1:
            assert a["methods"]["umca"]["entropy"] == b["methods"]["umca"]["entropy"]


# --------------------------------------------------------------------------- trials, sampler
@pytest.fixture(scope="module")
def small_bundle():
    from diagrams.bimanual import learn_from_directory
    from tests._regression_data import regression_demonstrations

    # the regression test's demonstrations (cached); a cheap plan: 2 start states, 1 task
    demos = regression_demonstrations()
    bundle = learn_from_directory(demos, random_state=0, progress=False, n_restarts=1,
                                  n_starts=2, n_samples=2, tasks=("lift",))
    return demos, bundle


def _assert_same_trials(a, b) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b, strict=True):
        assert ra.config == rb.config and ra.primitives == rb.primitives
        assert sorted(ra.arrays) == sorted(rb.arrays)
        for key in ra.arrays:
            assert_array_equal(ra.arrays[key], rb.arrays[key], err_msg=key)
        strip = {k: v for k, v in ra.meta.items() if k not in _TIMING}
        assert strip == {k: v for k, v in rb.meta.items() if k not in _TIMING}


def test_short_trials_are_bit_identical_on_the_cluster(cluster, small_bundle):
    """``evaluate``'s work unit on 2 trials cut at 1.5 s (the full trials: the slow test below)."""
    import dataclasses as dc

    from diagrams.bimanual import evaluation_configs
    from diagrams.bimanual._task_jobs import _trial_unit

    _, bundle = small_bundle
    configs = [dc.replace(c, max_time=1.5) for c in evaluation_configs("lift", 2, seed=4)]
    kw = dict(shared={"bundle": bundle}, progress=False)
    serial = map_units(_trial_unit, configs, **kw)
    distributed = map_units(_trial_unit, configs, executor=cluster, **kw)
    assert serial[0].arrays["t"][-1] >= 1.4
    _assert_same_trials(serial, distributed)


@pytest.mark.slow
def test_evaluation_trials_are_bit_identical_on_the_cluster(cluster, small_bundle):
    from diagrams.bimanual import evaluate

    _, bundle = small_bundle
    serial = evaluate(bundle, "lift", trials=2, seed=4, progress=False)
    distributed = evaluate(bundle, "lift", trials=2, seed=4, progress=False, executor=cluster)
    assert [r.config.box_y > 0 for r in serial] == [True, False]
    _assert_same_trials(serial, distributed)


@pytest.mark.slow
def test_simulation_sampler_is_bit_identical_on_the_cluster(cluster, small_bundle):
    from diagrams.bimanual import Demonstration
    from diagrams.bimanual._simulation_sampler import SimulationSampler, start_configs
    from models.phase import demonstration_sequence
    from models.sequencing import expand_prototypes

    demos, bundle = small_bundle
    loaded = [Demonstration.load(f) for f in sorted(demos.glob("*.npz"))]
    s = bundle.settings
    index = [int(i) for i in s["start_demonstrations"]]
    first = np.array([demonstration_sequence(d.arrays)[0][0] for d in loaded])[index]
    prototypes = expand_prototypes(bundle.phase_model, bundle.primitives, bundle.entries, first,
                                   s["dt"], int(round(s["settle_time"] / s["dt"])),
                                   planning_columns=s["planning_columns"])
    starts = start_configs([d.meta for d in loaded], index)
    # the first applicable primitives of each start state: a small instance of the sampler
    prototypes = [p for p in prototypes if len(p.prefix) == 0]
    assert len({p.start for p in prototypes}) == 2
    a = SimulationSampler(bundle, prototypes, starts, progress=False).simulate_all()
    b = SimulationSampler(bundle, prototypes, starts, progress=False,
                          executor=cluster).simulate_all()
    assert list(a.results_) == list(b.results_) and len(a.results_) >= 2
    for key, (path, phase) in a.results_.items():
        assert_array_equal(path, b.results_[key][0], err_msg=str(key))
        assert phase == b.results_[key][1]
    assert a.simulated_seconds_ == b.simulated_seconds_ > 0
