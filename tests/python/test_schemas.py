# SPDX-License-Identifier: BSD-3-Clause
"""The records' schemas and what is derived from them: the run summary's dict, text, stub and
sweep columns; the plant's simulate() results and zero-copy views, for one robot and a batch."""
import numpy as np
import pytest

import mobarm
from tolerances import ENGINES_AGREE_REL, FEW_ROUNDINGS


@pytest.fixture(scope="module")
def paper_run():
    return mobarm.run(mobarm.load_scenario("paper", duration_s=3.0), decimation=100)


def test_the_summary_dict_is_its_schema(paper_run):
    fields = mobarm.summary_fields()
    assert list(paper_run.summary) == [f[0] for f in fields]
    scenario = paper_run.scenario
    for name, unit, description, entries, dtype in fields:
        value = paper_run.summary[name]
        assert description
        if entries == 0:
            want = {"<U16": str, "i8": int, "f8": float}[dtype]
            assert isinstance(value, want), name
        else:
            n = len(scenario[entries]) if isinstance(entries, str) else entries
            assert len(value) == n, name
    # What the fold computes, against the recorded signals (every tick is folded; the record here
    # keeps every 100th, so the peak seen in it is a lower bound within one tick's change).
    peak = np.max(np.abs(paper_run.wheel_speed), axis=0)
    assert np.all(np.asarray(paper_run.summary["peak_wheel_speed_rad_s"]) >= peak)
    assert np.allclose(paper_run.summary["peak_wheel_speed_rad_s"], peak, rtol=1e-2)


def test_the_summary_text_has_one_line_per_figure(paper_run):
    lines = paper_run.summary_text.splitlines()
    fields = mobarm.summary_fields()
    assert len(lines) == 1 + len(fields)
    assert lines[0].startswith("scenario 'paper'")
    for line, (name, unit, description, _, _) in zip(lines[1:], fields):
        assert line.startswith(f"  {description}: "), (name, line)
        if unit:
            assert line.endswith(f" {unit}"), (name, line)


def test_robot_plant_results_and_views_follow_the_plant_schema():
    plant = mobarm.RobotPlant("paper")
    plant.reset([0.0, 0.0, 0.0], [1.5, 1.5, 1.5, 1.5])
    n = 40
    out = plant.simulate(np.tile([3.0, 2.0], (n, 1)), np.full((n, 4), 1500.0))
    outputs = mobarm.plant_output_fields()
    assert list(out) == [f[0] for f in outputs] + ["faults"]
    view = []
    for name, signal, unit, description, labels in outputs:
        assert out[name].shape == (n, len(labels)), name
        view.extend(out[name][-1])
    # The zero-copy view holds the same numbers, in the schema's order.
    assert len(plant.outputs) == len(view)
    np.testing.assert_array_equal(plant.outputs, view)
    assert len(plant.inputs) == sum(len(f[4]) for f in mobarm.plant_input_fields())
    # twist is the mean over the step: v from the pose's advance along the heading.
    pose, twist = out["pose"], out["twist"]
    step = np.hypot(np.diff(pose[:, 0]), np.diff(pose[:, 1]))
    np.testing.assert_allclose(step, np.abs(twist[1:, 0]) * 1e-4, rtol=1e-6, atol=FEW_ROUNDINGS)
    # Every output field names the Signals field the closed loop records it as.
    signals = {f[0] for f in mobarm.signal_fields()}
    for f in outputs + mobarm.plant_input_fields():
        assert f[1] in signals, f


def test_batched_results_follow_the_plant_schema():
    scenarios = [mobarm.load_scenario("paper", wheel__b0=b) for b in (40.0, 42.0, 44.0)]
    t = 30
    loops = mobarm.BatchedRobot(scenarios)
    loops.reset([0.0, 0.0, 0.0], [1.5, 1.5, 1.5, 1.5])
    out = loops.simulate(np.broadcast_to([10.0, 9.0], (t, 3, 2)), np.broadcast_to(np.full(4, 1.5), (t, 3, 4)))
    names = [f[0] for f in mobarm.plant_output_fields()] + [f[0] for f in mobarm.plant_input_fields()]
    assert list(out) == names + ["faults"]
    for name, _, _, _, labels in mobarm.plant_output_fields() + mobarm.plant_input_fields():
        assert out[name].shape == (t, 3, len(labels)), name
    plants = mobarm.BatchedRobotPlant(scenarios)
    plants.reset([0.0, 0.0, 0.0], [1.5, 1.5, 1.5, 1.5])
    open_loop = plants.simulate(out["voltages"], out["servo_commands"])
    assert list(open_loop) == [f[0] for f in mobarm.plant_output_fields()] + ["faults"]
    # The loops' recorded inputs drive the open-loop batch to the same outputs.
    for name in ("wheel_speeds", "pose", "twist"):
        np.testing.assert_allclose(open_loop[name], out[name], rtol=ENGINES_AGREE_REL, atol=FEW_ROUNDINGS)


@pytest.mark.parametrize("engine", ["exact", "batched"])
def test_task_state_follows_its_schema(engine):
    batch = mobarm._core.TaskBatch("paper", task="reach", num_envs=3, engine=engine)
    batch.reset(0)
    state = batch.state(2)
    fields = mobarm._core.task_state_fields()
    assert list(state) == [f[0] for f in fields]
    for name, unit, description, labels in fields:
        value = state[name]
        assert description
        if len(labels) > 1:
            assert len(value) == len(labels), name
        else:
            assert isinstance(value, (int, float)), name
