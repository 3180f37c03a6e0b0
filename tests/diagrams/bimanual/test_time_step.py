"""The bimanual station's 5 ms plant step: the same physics as 1 ms, and its own demonstrations."""

from __future__ import annotations

import dataclasses as dc
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_less
from pydrake.common.yaml import yaml_dump_typed

from diagrams.bimanual import DemonstrationConfig, run_demonstration
from diagrams.bimanual._task_jobs import _config_key
from diagrams.scenario import Scenario, load_scenario


def _scenario_with_step(tmp_path, step: float) -> str:
    scenario = load_scenario("bimanual_box")
    scenario.plant_config.time_step = step
    scenario.vibration.rate_hz = 1.0 / step
    path = tmp_path / f"bimanual_box_{step:g}.yaml"
    path.write_text(yaml_dump_typed(scenario, schema=Scenario))
    return str(path)


def test_a_changed_scenario_is_a_new_demonstration_set(tmp_path):
    """The cache key holds the loaded scenario, not only its name."""
    config = DemonstrationConfig()
    same = dc.replace(config, scenario=_scenario_with_step(tmp_path, 0.005))
    finer = dc.replace(config, scenario=_scenario_with_step(tmp_path, 0.001))
    assert load_scenario("bimanual_box").plant_config.time_step == 0.005
    assert _config_key(4, 0, config) != _config_key(4, 0, finer)
    # two files that differ only in the step: the step alone changes the key
    assert _config_key(4, 0, same) != _config_key(4, 0, finer)
    assert _config_key(4, 0, same) == _config_key(4, 0, dc.replace(same))


def test_the_key_reads_the_models_but_not_their_comments(tmp_path, monkeypatch):
    """A note edited in a model's XML comment keeps the demonstrations; a changed value not."""
    import types

    import sdf
    from diagrams.bimanual import _task_jobs

    models = Path(sdf.__file__).parent
    for f in models.glob("*.sdf"):
        (tmp_path / f.name).write_text(f.read_text())
    config = DemonstrationConfig()
    before = _config_key(4, 0, config)
    monkeypatch.setattr(_task_jobs, "sdf", types.SimpleNamespace(__file__=str(tmp_path / "x")))
    assert _config_key(4, 0, config) == before
    arm = tmp_path / "arm.sdf"
    text = arm.read_text()
    assert "<!--" in text
    arm.write_text(text.replace("<!--", "<!-- an edited note\n", 1))
    assert _config_key(4, 0, config) == before
    arm.write_text(text.replace("<mass>", "<mass>1", 1))
    assert _config_key(4, 0, config) != before


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 2])
def test_five_millisecond_step_grasps_pushes_and_lifts_as_one_millisecond(tmp_path, seed):
    """At 5 ms the box follows the 1 ms path to 1.5 mm, the squeeze force is the same to 1 %, the
    ground-truth phases agree on 99 % of the samples, and both demonstrations lift the box."""
    runs = {}
    for step in (0.001, 0.005):
        config = DemonstrationConfig(seed=seed, scenario=_scenario_with_step(tmp_path, step))
        runs[step] = run_demonstration(config)
    fine, coarse = runs[0.001], runs[0.005]
    n = min(len(fine["t"]), len(coarse["t"]))
    assert_array_less(np.abs(coarse["box_pose"][:n, :3] - fine["box_pose"][:n, :3]), 1.5e-3)
    assert np.mean(coarse["phase"][:n] == fine["phase"][:n]) >= 0.99
    both = fine["phase"][:n] >= 3
    for pair in ("contact.left_hand.box", "contact.right_hand.box"):
        assert_allclose(np.median(coarse[pair][:n, 1][both]), np.median(fine[pair][:n, 1][both]),
                        rtol=0.01)
    assert abs(coarse.meta["max_table_penetration"] - fine.meta["max_table_penetration"]) < 1e-4
    assert coarse.meta["push_max_tilt_deg"] < 0.2 and coarse.meta["push_max_rise"] < 2e-4
    assert coarse.meta["first_hand"] == fine.meta["first_hand"]
    assert fine.succeeded() and coarse.succeeded()
