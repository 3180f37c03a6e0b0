"""Transitions for the planner from the Drake station instead of the learned model.

:class:`SimulationSampler` answers the planner's question "what happens when primitive M runs
from prototype i" by simulation: each prototype is reached by replaying its primitive sequence
from its start state (the box placed as in the demonstration the start state came from), and
every applicable primitive is then run from a copy of that context. The physics is
deterministic, so one run per (prototype, primitive) stands for every sample. The phase after a
primitive is the phase estimator's (the same learned model filters the simulated state), so the
policy it gives is comparable with the one planned on the model alone; it is the comparison,
never a fallback.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Mapping, Sequence

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from diagrams.bimanual._task_loop import (
    TrialConfig,
    add_bundle_estimation,
    add_primitive_player,
    trial_scenario,
)
from diagrams.station import make_station
from models.sequencing import Prototype, TaskBundle, applicable_primitives

__all__ = ["SimulationSampler", "compare_with_simulation", "start_configs"]


def start_configs(metas: Sequence[Mapping], indices: Sequence[int]) -> list[TrialConfig]:
    """Trial configurations placing the box as in the demonstrations ``metas[indices]``."""
    out = []
    for i in indices:
        m = metas[int(i)]
        out.append(TrialConfig(box_x=float(m["box_xyz"][0]), box_y=float(m["box_xyz"][1]),
                               box_yaw_deg=float(m["box_yaw_deg"]),
                               box_size=tuple(float(v) for v in m["box_size"]),
                               box_mass=float(m["box_mass"])))
    return out


class _Executor:
    """A station with the phase estimator and the DMP source, primitives commanded by hand."""

    def __init__(self, bundle: TaskBundle, config: TrialConfig) -> None:
        scenario = trial_scenario(config)
        self.period = scenario.control_period
        builder = DiagramBuilder()
        station = builder.AddSystem(make_station(scenario))
        self.features, self.estimator, ports = add_bundle_estimation(
            builder, station, bundle, scenario, config.sensor_seed)
        self._state_port = ports["state"]
        self.source, _ = add_primitive_player(builder, station, bundle, self.estimator,
                                              self.period)
        self.diagram = builder.Build()
        self.diagram.set_name("primitive_executor")
        self.settle = float(bundle.settings["settle_time"])
        self.durations = [p.duration for p in bundle.primitives]

    def initial_context(self):
        context = self.diagram.CreateDefaultContext()
        self._fix(context, -1, 0)
        simulator = Simulator(self.diagram, context)
        simulator.Initialize()
        simulator.AdvanceTo(self.settle)
        return context

    def _fix(self, context, index: int, trigger: int) -> None:
        ctx = self.source.GetMyContextFromRoot(context)
        self.source.GetInputPort("primitive.index").FixValue(ctx, [float(index)])
        self.source.GetInputPort("primitive.trigger").FixValue(ctx, [float(trigger)])

    def run(self, context, index: int, trigger: int):
        """Run primitive ``index`` from (a copy of) ``context``: the state path and the phase."""
        context = context.Clone()
        self._fix(context, index, trigger)
        simulator = Simulator(self.diagram, context)
        f_ctx = self.features.GetMyContextFromRoot(context)
        e_ctx = self.estimator.GetMyContextFromRoot(context)
        port = self._state_port
        path = [port.Eval(f_ctx).copy()]
        end = context.get_time() + self.durations[index] + self.settle + self.period
        while context.get_time() < end - 1e-9:
            simulator.AdvanceTo(min(context.get_time() + self.period, end))
            path.append(port.Eval(f_ctx).copy())
        phase = int(self.estimator.GetOutputPort("phase.most_likely").Eval(e_ctx)[0])
        return context, np.array(path), phase


def _schedule(prototypes: Sequence[Prototype], entries, members: list[int]) -> list[tuple]:
    """The (prototype, primitive) runs from one start, in order: a prototype is simulated once
    the run reaching it has been (shortest prefixes first); one reached by a primitive its
    parent does not run is skipped."""
    reached: set[tuple] = {()}
    runs = []
    for i in sorted(members, key=lambda k: len(prototypes[k].prefix)):
        proto = prototypes[i]
        if proto.prefix not in reached:
            continue
        for a in applicable_primitives(entries, proto.phase):
            runs.append((i, a))
            if not entries[a].is_task:
                reached.add(proto.prefix + (a,))
    return runs


def _simulate_start(job: tuple, bundle: TaskBundle, prototypes: Sequence[Prototype],
                    starts: Sequence[TrialConfig]) -> tuple[dict, float]:
    """One work unit: every scheduled run from one start state, in its own station.

    ``job`` is ``(start, runs, first_trigger)``; the primitive triggers count on from
    ``first_trigger`` as they would in one serial pass over all starts.
    """
    start, runs, first_trigger = job
    entries = bundle.entries
    executor = _Executor(bundle, starts[start])
    contexts = {(): executor.initial_context()}
    results, simulated = {}, 0.0
    for n, (i, a) in enumerate(runs):
        prefix = prototypes[i].prefix
        t0 = contexts[prefix].get_time()
        ctx, path, phase = executor.run(contexts[prefix], a, first_trigger + n + 1)
        simulated += ctx.get_time() - t0
        results[(i, a)] = (path, phase)
        if not entries[a].is_task:
            contexts[prefix + (a,)] = ctx
    return results, simulated


class SimulationSampler:
    """``sampler(prototype_index, primitive_index, n_samples, rng)`` for :class:`TaskPlanner`.

    Parameters
    ----------
    bundle : TaskBundle
        The learned system (phase model and library; its policies are not used).
    prototypes : sequence of Prototype
        The planner's prototypes (:func:`models.sequencing.expand_prototypes`), in order.
    starts : sequence of TrialConfig
        Where the box stands for each start state (:func:`start_configs`).
    progress : bool
        A progress bar over the simulated start states.
    workers, scheduler, executor
        Where the start states are simulated (:func:`diagrams.executors.make_executor`; one
        work unit per start state, each in its own station): serial by default. The results do
        not depend on it.

    Attributes
    ----------
    results_ : dict of (int, int) to (ndarray, int)
        The simulated state path (T, ds) and final phase per (prototype, primitive).
    simulated_seconds_, wall_seconds_ : float
        Simulated time and wall time spent.
    """

    def __init__(self, bundle: TaskBundle, prototypes: Sequence[Prototype],
                 starts: Sequence[TrialConfig], progress: bool = True, *,
                 workers: int | None = None, scheduler: str | None = None,
                 executor=None) -> None:
        self.bundle = bundle
        self.prototypes = list(prototypes)
        self.starts = list(starts)
        self.progress = progress
        self.workers = workers
        self.scheduler = scheduler
        self.executor = executor
        self.results_: dict[tuple[int, int], tuple[np.ndarray, int]] = {}
        self.simulated_seconds_ = 0.0
        self.wall_seconds_ = 0.0

    def simulate_all(self) -> SimulationSampler:
        """Simulate every applicable primitive from every prototype (one unit per start)."""
        from diagrams.executors import map_units, use_executor

        wall = time.perf_counter()
        by_start: dict[int, list[int]] = {}
        for i, p in enumerate(self.prototypes):
            by_start.setdefault(p.start, []).append(i)
        jobs, trigger = [], 0
        for start, members in by_start.items():
            runs = _schedule(self.prototypes, self.bundle.entries, members)
            jobs.append((start, runs, trigger))
            trigger += len(runs)
        shared = {"bundle": self.bundle, "prototypes": self.prototypes, "starts": self.starts}
        with use_executor(self.executor, self.workers, self.scheduler) as ex:
            done = map_units(_simulate_start, jobs, executor=ex, shared=shared,
                             desc="simulation sampler (start states)",
                             describe=lambda job: (f"start state {job[0]} ({len(job[1])} "
                                                   f"primitive runs, {self.starts[job[0]]})"),
                             progress=self.progress)
        self.results_ = {}
        self.simulated_seconds_ = 0.0
        for results, simulated in done:
            self.results_.update(results)
            self.simulated_seconds_ += simulated
        self.wall_seconds_ = time.perf_counter() - wall
        return self

    def __call__(self, i: int, a: int, m: int, rng: np.random.Generator):
        if not self.results_:
            self.simulate_all()
        if (i, a) not in self.results_:
            raise ValueError(f"prototype {i} was not reached in simulation (its primitive "
                             f"sequence from the start was not simulated)")
        path, phase = self.results_[(i, a)]
        return np.repeat(path[None], m, axis=0), np.full(m, phase)


def compare_with_simulation(bundle: TaskBundle, metas: Sequence[Mapping],
                            first_states: np.ndarray, progress: bool = True, *,
                            workers: int | None = None, scheduler: str | None = None,
                            executor=None) -> dict:
    """Plan every task of ``bundle`` on simulated transitions and compare with its policies.

    Parameters
    ----------
    bundle : TaskBundle
    metas : sequence of mapping
        The metadata of the demonstrations the bundle was learned from (box placement), in the
        learning order.
    first_states : ndarray, shape (n_demonstrations, ds)
        Their first states in the bundle's state (``bundle.state``: e.g.
        ``models.sequencing.state_space(bundle.state).sequences(demos)``' first rows).
    progress : bool
    workers, scheduler, executor
        Where the simulation sampler runs (:class:`SimulationSampler`); serial by default.

    Returns
    -------
    dict
        ``prototypes``, ``pairs`` simulated, ``simulated_s`` and ``wall_s`` of the simulation
        sampler, ``model_sampling_s`` (the same transitions drawn from the model), and per task
        ``agreement`` (share of prototypes where both policies pick the same primitive),
        ``model_sequences`` / ``simulation_sequences`` (greedy sequences from the start
        states and how often each occurs).
    """
    from models.sequencing import TaskPlanner, expand_prototypes, make_task, state_space

    s = bundle.settings
    names = state_space(bundle.state).names
    index = [int(i) for i in s["start_demonstrations"]]
    starts = np.asarray(first_states, float)[index]
    prototypes = expand_prototypes(bundle.phase_model, bundle.primitives, bundle.entries, starts,
                                   s["dt"], int(round(s["settle_time"] / s["dt"])),
                                   planning_columns=s["planning_columns"])
    sampler = SimulationSampler(bundle, prototypes, start_configs(metas, index), progress,
                                workers=workers, scheduler=scheduler,
                                executor=executor).simulate_all()
    out = {"prototypes": len(prototypes), "pairs": len(sampler.results_),
           "simulated_s": sampler.simulated_seconds_, "wall_s": sampler.wall_seconds_,
           "tasks": {}}
    for task, policy in bundle.policies.items():
        kw = dict(bandwidth=s["bandwidth"], dt=s["dt"], settle_time=s["settle_time"],
                  random_state=0)
        t0 = time.process_time()  # the model's transitions, drawn anew (the bundle's cost)
        TaskPlanner(make_task(task, names), s["planning_columns"], n_samples=s["n_samples"],
                    **kw).fit(
            bundle.phase_model, bundle.primitives, bundle.entries, starts)
        out["model_sampling_s"] = time.process_time() - t0
        sim = TaskPlanner(make_task(task, names), s["planning_columns"], n_samples=1, **kw).fit(
            bundle.phase_model, bundle.primitives, bundle.entries, starts, sampler=sampler)
        if not np.array_equal(sim.policy_.prototypes_, policy.prototypes_):
            raise ValueError(f"the bundle's {task!r} policy has other prototypes than the "
                             "expansion from its start states")
        primitive_names = policy.action_names_
        model_view = copy.copy(sim)  # the bundle's policy on the same prototype tree
        model_view.policy_ = policy
        out["tasks"][task] = {
            "agreement": float(np.mean(policy.policy_ == sim.policy_.policy_)),
            "model_sequences": {" -> ".join(k): v for k, v in model_view.sequences().items()},
            "simulation_sequences": {" -> ".join(k): v for k, v in sim.sequences().items()},
            "primitives": list(primitive_names),
        }
    return out
