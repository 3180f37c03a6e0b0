"""The bimanual station's 2 ms plant step: the same physics as 1 ms, and its own demonstrations."""

from __future__ import annotations

import dataclasses as dc

import pytest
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
    same = dc.replace(config, scenario=_scenario_with_step(tmp_path, 0.002))
    finer = dc.replace(config, scenario=_scenario_with_step(tmp_path, 0.001))
    assert load_scenario("bimanual_box").plant_config.time_step == 0.002
    assert _config_key(4, 0, config) != _config_key(4, 0, finer)
    # two files that differ only in the step: the step alone changes the key
    assert _config_key(4, 0, same) != _config_key(4, 0, finer)
    assert _config_key(4, 0, same) == _config_key(4, 0, dc.replace(same))


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_two_millisecond_step_pushes_and_lifts_as_one_millisecond(tmp_path, seed):
    """The first hand's push moves the box by the same amount at 1 ms and 2 ms (to 0.5 mm), the
    box stays on the table while pushed, and both demonstrations lift it."""
    runs = {}
    for step in (0.001, 0.002):
        config = DemonstrationConfig(seed=seed, scenario=_scenario_with_step(tmp_path, step))
        runs[step] = run_demonstration(config)
    fine, coarse = runs[0.001].meta, runs[0.002].meta
    assert coarse["box_displacement"] > 0.01
    assert abs(coarse["box_displacement"] - fine["box_displacement"]) < 5e-4
    assert abs(coarse["max_table_penetration"] - fine["max_table_penetration"]) < 1e-5
    assert coarse["push_max_tilt_deg"] < 0.1 and coarse["push_max_rise"] < 1e-4
    assert coarse["first_hand"] == fine["first_hand"]
    assert runs[0.001].succeeded() and runs[0.002].succeeded()
