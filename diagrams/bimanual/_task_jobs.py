"""The end-to-end jobs of the bimanual task: cached demonstrations, learning, evaluation.

- :func:`cached_demonstrations`: the scripted demonstrations, generated once into the cache
  (keyed by their count, seed and configuration), then read from it;
- :func:`learn_from_directory`: a :class:`models.sequencing.TaskBundle` from saved
  demonstrations; :func:`cached_bundle`: the same, learned once per demonstration set and
  learning-code version, then read from the cache;
- :func:`evaluation_configs` / :func:`evaluate`: trials of a task with the box on both sides of
  the table, positions drawn from their own seeded generator (a stream apart from the
  demonstrations').
"""

from __future__ import annotations

import dataclasses as dc
import fcntl
import hashlib
import json
import re
import shutil
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

import sdf
from diagrams.bimanual._demonstrations import (
    Demonstration,
    DemonstrationConfig,
    generate_demonstrations,
)
from diagrams.bimanual._task_loop import TrialConfig, TrialResult, run_trial
from diagrams.scenario import Scenario, load_scenario
from models.sequencing import TaskBundle, learn_task_bundle, state_space
from sdf import cache_dir

__all__ = [
    "DEFAULT_DEMONSTRATIONS",
    "cached_bundle",
    "cached_demonstrations",
    "demonstrations_directory",
    "learning_code_key",
    "default_bundle_path",
    "evaluate",
    "evaluation_configs",
    "learn_from_directory",
    "load_demonstration_arrays",
]

DEFAULT_DEMONSTRATIONS = 30
_EVALUATION_STREAM = 7919  # the evaluation boxes' generator: np.random.default_rng([seed, this])


#: an XML comment: the models' notes, which the physics does not read
_XML_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)


def _scenario_text(name_or_path: str) -> str:
    """What a demonstration's physics depends on besides its config: the loaded scenario (so an
    edited time step or box is a new set) and the hand-written models it is built from, without
    their XML comments (a note edited in a model is the same set)."""
    try:
        text = yaml_dump_typed(load_scenario(name_or_path), schema=Scenario)
    except (OSError, ValueError):  # the demonstrations themselves will report it, seed by seed
        text = f"unloadable scenario {name_or_path}"
    models = Path(sdf.__file__).parent
    return text + "".join(_XML_COMMENT.sub("", f.read_text())
                          for f in sorted(models.glob("*.sdf")))


def _config_key(n: int, seed: int, config: DemonstrationConfig) -> str:
    text = json.dumps({"n": n, "seed": seed, "config": dc.asdict(config),
                       "scenario": _scenario_text(config.scenario)}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def demonstrations_directory(n: int = DEFAULT_DEMONSTRATIONS, seed: int = 0,
                             config: DemonstrationConfig | None = None,
                             root: Path | None = None) -> Path:
    """Where :func:`cached_demonstrations` keeps this set, whether or not it was generated.

    Examples
    --------
    >>> from diagrams.bimanual import demonstrations_directory
    >>> demonstrations_directory(30, seed=0).name.startswith("bimanual_")
    True
    """
    config = config or DemonstrationConfig()
    base = Path(root) if root is not None else cache_dir() / "demonstrations"
    return base / f"bimanual_{_config_key(n, seed, config)}"


def cached_demonstrations(n: int = DEFAULT_DEMONSTRATIONS, seed: int = 0,
                          config: DemonstrationConfig | None = None,
                          processes: int | None = None, root: Path | None = None, *,
                          workers: int | None = None, scheduler: str | None = None,
                          executor=None, progress: bool = True) -> Path:
    """Directory of ``n`` demonstrations (seeds ``seed ...``), generated on the first call.

    The directory name is a key of ``n``, ``seed``, ``config``, the loaded scenario and the
    hand-written models in ``sdf/`` (not of where they ran: the units are seeded by their own
    seeds); it is complete (written to a temporary directory and
    renamed once every demonstration succeeded) or absent, and a lock file lets one process
    generate it while others wait. ``workers`` / ``scheduler`` / ``executor`` (``processes``:
    the former name of ``workers``) choose where the demonstrations run
    (:func:`generate_demonstrations`); serial by default.
    """
    out = demonstrations_directory(n, seed, config, root)
    base = out.parent
    config = config or DemonstrationConfig()
    if out.is_dir() and len(list(out.glob("*.npz"))) == n:
        return out
    base.mkdir(parents=True, exist_ok=True)
    with open(base / f"{out.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process generating the same set waits here
        if out.is_dir() and len(list(out.glob("*.npz"))) == n:
            return out
        tmp = base / f"{out.name}.partial"
        tmp.mkdir(parents=True, exist_ok=True)
        for f in tmp.glob("*.npz"):
            f.unlink()
        try:
            generate_demonstrations(tmp, n=n, seed=seed, processes=processes, config=config,
                                    workers=workers, scheduler=scheduler, executor=executor,
                                    progress=progress)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)  # no partial set is left behind
            raise
        if out.exists():
            for f in out.glob("*"):
                f.unlink()
            out.rmdir()
        tmp.rename(out)
    return out


def load_demonstration_arrays(directory: str | Path) -> list[dict[str, np.ndarray]]:
    """The arrays of every demonstration ``*.npz`` in ``directory``, in file-name order."""
    files = sorted(Path(directory).glob("*.npz"))
    if not files:
        raise ValueError(f"no demonstration files (*.npz) in {directory}")
    return [Demonstration.load(f).arrays for f in files]


def learn_from_directory(directory: str | Path, random_state: int = 0,
                         progress: bool = True, **settings) -> TaskBundle:
    """Learn a bundle from the demonstrations saved in ``directory``."""
    return learn_task_bundle(load_demonstration_arrays(directory), random_state=random_state,
                             progress=progress, **settings)


def learning_code_key() -> str:
    """A hash of the learning code's sources (``models/``): a cached bundle is relearned when
    any of them changes."""
    import models

    root = Path(models.__file__).resolve().parent
    digest = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        digest.update(f.relative_to(root).as_posix().encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()[:16]


def _state_tail(state: str, separator: str = "_") -> str:
    """What a bundle learned on ``state`` adds to its file name (and stamp): nothing for the
    phase state (the names bundles had before the sensed state existed), else the state's
    name after ``separator``."""
    state_space(state)  # a clear error for an unknown state
    return "" if state == "phase" else f"{separator}{state}"


def cached_bundle(directory: str | Path, path: str | Path | None = None,
                  random_state: int = 0, progress: bool = True,
                  state: str = "phase") -> tuple[TaskBundle, bool]:
    """The bundle learned from the demonstrations in ``directory``, learned on the first call.

    The file (``path``, default ``<cache>/bundles/<directory name>_rs<random_state>.npz``, with
    ``_sensed`` before the suffix for ``state="sensed"``) is reused while its stamp
    (``.source`` beside it: the demonstration set's name, the seed, the state and
    :func:`learning_code_key`) matches; else it is learned with the default settings on
    ``state`` (:func:`learn_from_directory`) and written. A lock file lets one process learn
    while others wait.

    Returns
    -------
    bundle : TaskBundle
    cached : bool
        Whether it was read from the cache.
    """
    directory = Path(directory)
    rs = int(random_state)
    state_space(state)  # a clear error for an unknown state, before anything is learned
    path = Path(path) if path is not None else (
        cache_dir() / "bundles" / f"{directory.name}_rs{rs}{_state_tail(state)}.npz")
    stamp = path.with_suffix(".source")
    key = f"{directory.name} {rs} {learning_code_key()}{_state_tail(state, ' ')}"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_suffix(".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # another process learning the same bundle: wait
        if path.exists() and stamp.exists() and stamp.read_text() == key:
            return TaskBundle.load(path, scenario="bimanual_box"), True
        bundle = learn_from_directory(directory, random_state=rs, progress=progress,
                                      state=state)
        tmp = path.with_name(path.stem + ".partial.npz")
        bundle.save(tmp)
        tmp.replace(path)
        stamp.write_text(key)
        return bundle, False


def default_bundle_path(state: str = "phase") -> Path:
    """Where ``make demo`` writes the bundle learned on ``state`` (in the cache)."""
    return cache_dir() / "bundles" / f"bimanual_box{_state_tail(state)}.npz"


def evaluation_configs(task: str, trials: int = 20, seed: int = 0) -> list[TrialConfig]:
    """``trials`` box placements, half on the left (+y) and half on the right of the centre.

    |y| is uniform in [0.04, 0.11] m, x in [0.58, 0.62] m, yaw in [-3, 3] degrees, drawn from
    ``np.random.default_rng([seed, 7919])``; trial ``k``'s sensor seed (a bundle learned on the
    sensed state) is ``100000 seed + k``.
    """
    if int(trials) < 1:
        raise ValueError(f"trials must be >= 1, got {trials!r}")
    rng = np.random.default_rng([int(seed), _EVALUATION_STREAM])
    out = []
    for k in range(int(trials)):
        side = 1.0 if k < (int(trials) + 1) // 2 else -1.0
        out.append(TrialConfig(task=task, box_y=side * float(rng.uniform(0.04, 0.11)),
                               box_x=float(rng.uniform(0.58, 0.62)),
                               box_yaw_deg=float(rng.uniform(-3.0, 3.0)),
                               sensor_seed=100_000 * int(seed) + k))
    return out


def _trial_unit(config: TrialConfig, bundle: TaskBundle) -> TrialResult:
    """One work unit: a closed-loop trial (its Diagram built on the worker)."""
    return run_trial(bundle, config)


def evaluate(bundle: TaskBundle, task: str, trials: int = 20, seed: int = 0,
             progress: bool = True, *, workers: int | None = None,
             scheduler: str | None = None, executor=None) -> list[TrialResult]:
    """Run :func:`evaluation_configs` trials of ``task`` in the closed loop.

    The trials are independent work units (the box placements are drawn here, before they
    run), so the results are the same serially (the default), on ``workers`` local processes,
    on a Dask ``scheduler``'s workers or on an open ``executor``
    (:func:`diagrams.executors.make_executor`); the bundle is sent to each worker once. A
    trial that fails twice raises :class:`diagrams.executors.UnitError` naming it.
    """
    from diagrams.executors import map_units, use_executor

    configs = evaluation_configs(task, trials, seed)

    def describe(c: TrialConfig) -> str:
        return (f"{task} trial {configs.index(c)}: box at x = {c.box_x:.3f}, "
                f"y = {c.box_y:+.3f} m, yaw {c.box_yaw_deg:+.2f} deg")

    with use_executor(executor, workers, scheduler) as ex:
        return map_units(_trial_unit, configs, executor=ex, shared={"bundle": bundle},
                         desc=f"evaluate {task}", describe=describe, progress=progress)
