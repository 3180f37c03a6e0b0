"""The learned task system in one file: phase model, phase names, primitive library, policies.

Phase indices differ from fit to fit, so the pieces that refer to them (the library's phase
transitions, the policies' prototype phases) are only meaningful together: they are saved and
loaded as one bundle, one ``.npz`` whose arrays are those of the components' own files under a
prefix per component, plus JSON metadata with the bundle's schema version and scenario.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from models.dmp import Primitive, load_primitives, save_primitives
from models.npdp import NPDPPolicyIteration
from models.persistence import load_model, save_model
from models.phase import STARHMM
from models.sequencing._library_learning import LibraryEntry

__all__ = ["BUNDLE_SCHEMA", "TaskBundle"]

BUNDLE_KIND = "TaskBundle"
BUNDLE_SCHEMA = 1


def _pack(saver, prefix: str) -> dict[str, np.ndarray]:
    """Arrays of the file a component's ``save`` writes, keys prefixed."""
    with tempfile.TemporaryDirectory() as tmp:
        path = saver(Path(tmp) / "part.npz")
        with np.load(path, allow_pickle=False) as data:
            return {f"{prefix}/{k}": data[k] for k in data.files}


def _unpack(arrays: Mapping[str, np.ndarray], prefix: str, loader):
    """Rebuild a component's file from the prefixed arrays and load it."""
    part = {k[len(prefix) + 1:]: v for k, v in arrays.items() if k.startswith(prefix + "/")}
    if not part:
        raise ValueError(f"the bundle has no component {prefix!r}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "part.npz"
        np.savez(path, **part)
        return loader(path)


def _load_phase_model(arrays: Mapping[str, np.ndarray], path: str | Path) -> STARHMM:
    """The bundle's STARHMM; its feature map is looked up by its registered name
    (:func:`models.phase.register_feature_map`), never imported from a name in the file."""
    try:
        return _unpack(arrays, "phase_model", STARHMM.load)
    except ValueError as exc:
        raise ValueError(f"{path}: its phase model cannot be read: {exc}") from exc


@dataclass
class TaskBundle:
    """A phase model, its phase names, a primitive library and one policy per task.

    Attributes
    ----------
    scenario : str
        Name of the scenario the demonstrations came from.
    phase_model : STARHMM
    phase_names : list of str
        Name of each learned phase (:func:`models.sequencing.phase_names`).
    primitives : list of Primitive
    entries : list of LibraryEntry
        Where each primitive applies, same order as ``primitives``.
    policies : dict of str to NPDPPolicyIteration
        Task name -> fitted policy (states: planning features, then the phase).
    settings : dict
        JSON-serialisable learning settings (planning columns, control period, settle time,
        ...).
    """

    scenario: str
    phase_model: STARHMM
    phase_names: list[str]
    primitives: list[Primitive]
    entries: list[LibraryEntry]
    policies: dict[str, NPDPPolicyIteration] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def state(self) -> str:
        """The state the bundle was learned on: ``"phase"`` (bundles written before the
        setting existed) or ``"sensed"`` (:data:`models.sequencing.STATE_SPACES`)."""
        return str(self.settings.get("state", "phase"))

    @property
    def noise_scale(self) -> float:
        """The sensor models' noise scale of a ``"sensed"`` bundle (1 when not recorded)."""
        return float(self.settings.get("noise_scale", 1.0))

    def primitive_names(self) -> list[str]:
        """Names of the library's primitives, in index order."""
        return [p.name for p in self.primitives]

    def save(self, path: str | Path) -> Path:
        """Write the bundle to one ``.npz`` (arrays + JSON metadata, no pickle).

        The phase model's feature map is stored by its registered name
        (:func:`models.phase.register_feature_map`; ``transition_features`` is built in); an
        unregistered map raises a ``ValueError`` before anything is written.
        """
        arrays = _pack(self.phase_model.save, "phase_model")
        arrays.update(_pack(lambda p: save_primitives(p, self.primitives), "library"))
        for name, policy in self.policies.items():
            arrays.update(_pack(policy.save, f"policy.{name}"))
        meta = {"scenario": self.scenario, "phase_names": list(self.phase_names),
                "entries": [[e.name, e.source, e.target, e.n_segments] for e in self.entries],
                "tasks": sorted(self.policies), "settings": self.settings}
        json.dumps(meta)  # fails here, not half-way through the write, if not serialisable
        return save_model(path, BUNDLE_KIND, BUNDLE_SCHEMA, arrays, meta)

    @classmethod
    def load(cls, path: str | Path, scenario: str | None = None) -> TaskBundle:
        """Read a bundle written by :meth:`save`.

        Parameters
        ----------
        path : str or Path
        scenario : str, optional
            If given, the bundle must have been learned in this scenario.

        Raises
        ------
        ValueError
            If the file is not a bundle, has another schema version, or another scenario, or
            its phase model cannot be read (e.g. names an unregistered feature map).
        """
        arrays, meta = load_model(path, BUNDLE_KIND, BUNDLE_SCHEMA)
        if scenario is not None and meta["scenario"] != scenario:
            raise ValueError(f"{path} was learned in scenario {meta['scenario']!r}, not "
                             f"{scenario!r}")
        entries = [LibraryEntry(n, s, t, c) for n, s, t, c in meta["entries"]]
        return cls(
            scenario=meta["scenario"],
            phase_model=_load_phase_model(arrays, path),
            phase_names=list(meta["phase_names"]),
            primitives=_unpack(arrays, "library", load_primitives),
            entries=entries,
            policies={t: _unpack(arrays, f"policy.{t}", NPDPPolicyIteration.load)
                      for t in meta["tasks"]},
            settings=dict(meta["settings"]),
        )

    def describe(self) -> str:
        """A few lines: the phases, the library and the tasks."""
        lines = [f"scenario {self.scenario}: phases {', '.join(self.phase_names)}"]
        for e, p in zip(self.entries, self.primitives, strict=True):
            where = "any phase, ends the trial" if e.is_task else (
                f"{self.phase_names[e.source]} -> {self.phase_names[e.target]}, "
                f"{e.n_segments} segments")
            lines.append(f"  {e.name}: {'+'.join(p.hands)} in the {p.frame} frame, "
                         f"{p.duration:.2f} s ({where})")
        for t, pol in self.policies.items():
            lines.append(f"  policy {t}: {len(pol.prototypes_)} prototypes, "
                         f"{pol.n_iter_} iterations")
        return "\n".join(lines)
