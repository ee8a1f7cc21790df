# SPDX-License-Identifier: BSD-3-Clause
"""The co-simulation FMUs through FMPy (an independent FMI master): validation, the closed loop
against the native run at 0.1 ms and 10 ms, the plant against RobotPlant, state round trips,
independent instances, and errors that name the parameter."""
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

import mobarm

fmpy = pytest.importorskip("fmpy")
from fmpy.simulation import instantiate_fmu  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402
from tolerances import CLOSED_FORM_REL

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = Path(os.environ.get("MOBARM_FMU_DIR", ROOT / "build" / "release" / "fmu"))
NAMES = [f"mobarm_{m}-fmi{v}.fmu" for m in ("plant", "closed_loop") for v in (2, 3)]


def fmu_path(model: str, version: int) -> Path:
    path = FMU_DIR / f"mobarm_{model}-fmi{version}.fmu"
    if not path.exists():
        pytest.fail(f"{path} not found: build the CMake target mobarm_fmus first (make test does)")
    return path


class Slave:
    """One FMU instance driven as a co-simulation master drives it (FMPy's FMI 2 / 3 wrappers),
    with every message its logger received."""

    def __init__(self, path: Path, tmp: Path):
        self.md = fmpy.read_model_description(str(path))
        self.version = 3 if self.md.fmiVersion.startswith("3") else 2
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.log: list[str] = []
        if self.version == 3:
            def logger(env, status, category, message):
                self.log.append(message.decode())
        else:
            def logger(env, name, status, category, message):
                self.log.append(message.decode())
        self._logger = logger
        unzipped = fmpy.extract(str(path), unzipdir=str(tmp / f"u{id(self)}"))
        self.fmu = instantiate_fmu(unzipped, self.md, "CoSimulation", logger=logger)
        self.time = 0.0

    def set(self, **values):
        for name, value in values.items():
            name = name.replace("__", ".")
            vr = [self.vr[name]]
            if isinstance(value, str):
                self.fmu.setString(vr, [value])
            elif isinstance(value, bool):
                (self.fmu.setBoolean if self.version == 3 else self.fmu.setBoolean)(vr, [value])
            elif self.version == 3:
                self.fmu.setFloat64(vr, [float(value)])
            else:
                self.fmu.setReal(vr, [float(value)])

    def initialize(self, **parameters):
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
            self.set(**parameters)
            self.fmu.enterInitializationMode()
        else:
            self.set(**parameters)
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        return self

    def get(self) -> np.ndarray:
        vrs = [self.vr[n] for n in self.outputs]
        return np.array(self.fmu.getFloat64(vrs) if self.version == 3 else self.fmu.getReal(vrs))

    def step(self, h: float, n: int = 1) -> np.ndarray:
        rows = []
        for _ in range(n):
            self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=h)
            self.time += h
            rows.append(self.get())
        return np.array(rows)

    def get_state(self):
        return self.fmu.getFMUState() if self.version == 3 else self.fmu.getFMUstate()

    def set_state(self, state):
        return self.fmu.setFMUState(state) if self.version == 3 else self.fmu.setFMUstate(state)

    def serialize(self, state) -> bytes:
        return self.fmu.serializeFMUState(state) if self.version == 3 else self.fmu.serializeFMUstate(state)

    def deserialize(self, data: bytes):
        return self.fmu.deserializeFMUState(data) if self.version == 3 else self.fmu.deSerializeFMUstate(data)


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validates_every_fmu(name):
    path = fmu_path(name.split("-")[0][len("mobarm_"):], int(name[-5]))
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    units = {v.name: v.unit for v in md.modelVariables}
    assert units["wheel.b0"] == "rad/(V s^3)" and units["x_m"] == "m"
    described = {v.name: v.description for v in md.modelVariables}
    fields = {key: description for key, _, description, _ in mobarm.scenario_fields()}
    assert described["wheel.b0"] == fields["wheel.b0"]  # the scenario schema's own words


@pytest.fixture(scope="module")
def native():
    return mobarm.run("paper").columns()


@pytest.mark.parametrize("version,step,stop", [(3, 1e-4, 120.0), (3, 1e-2, 120.0), (2, 1e-2, 120.0),
                                               (2, 1e-4, 12.0)])
def test_the_closed_loop_fmu_is_the_native_run_at_every_communication_point(native, version, step, stop):
    result = fmpy.simulate_fmu(str(fmu_path("closed_loop", version)), stop_time=stop, step_size=step,
                               output_interval=step)
    every = round(step / 1e-4)
    rows = min(len(result), len(native["x_m"][::every]))
    assert rows >= round(stop / step)
    np.testing.assert_allclose(result["time"][:rows], native["time_s"][::every][:rows], rtol=0, atol=1e-9)
    for name in result.dtype.names[1:]:
        np.testing.assert_allclose(result[name][:rows], native[name][::every][:rows], rtol=0, atol=1e-9,
                                   err_msg=name)
    assert result["mode"][0] == 0 and (stop < 100 or result["mode"][-1] == 4)  # driving, then done


@pytest.mark.parametrize("version", [2, 3])
def test_the_plant_fmu_is_robot_plant_under_held_inputs(tmp_path, version):
    slave = Slave(fmu_path("plant", version), tmp_path).initialize()
    rng = np.random.default_rng(4)
    h, n = 5e-3, 80  # 50 ticks per communication step
    voltages = rng.uniform(-8, 8, (n, 2))
    commands = 1571 + rng.uniform(-300, 300, (n, 4))
    rows = []
    for k in range(n):
        slave.set(**{"command.voltage_right_v": voltages[k, 0], "command.voltage_left_v": voltages[k, 1]},
                  **{f"command.cmd_{j}": commands[k, i] for i, j in enumerate(("theta1", "theta2", "theta3",
                                                                                  "gripper"))})
        rows.append(slave.step(h)[0])
    rows = np.array(rows)
    plant = mobarm.RobotPlant("paper")
    loop = mobarm.MobileManipulator("paper")
    loop.step()  # the closed loop's tick 0: where the plant FMU starts too
    plant.reset(list(loop.last.pose[:3]), list(loop.last.joint_angle))
    out = plant.simulate(np.repeat(voltages, 50, axis=0), np.repeat(commands, 50, axis=0))
    index = {name: i for i, name in enumerate(slave.outputs)}
    at = slice(49, None, 50)  # after the 50th tick of each communication step
    np.testing.assert_array_equal(rows[:, index["wheel_speed_right_rad_s"]], out["wheel_speeds"][at, 0])
    np.testing.assert_array_equal(rows[:, index["theta2_rad"]], out["joint_angles"][at, 1])
    np.testing.assert_array_equal(rows[:, index["x_m"]], out["pose"][at, 0])
    arm = mobarm.ArmKinematics("default")
    tool = arm.forward(out["joint_angles"][at, :3])
    np.testing.assert_allclose(rows[:, [index["tool_x_m"], index["tool_y_m"], index["tool_z_m"]]], tool,
                               rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", [2, 3])
def test_a_state_round_trip_reproduces_the_rest_bit_for_bit(tmp_path, version):
    slave = Slave(fmu_path("closed_loop", version), tmp_path).initialize()
    slave.step(1e-2, 960)  # into the arm phase
    state = slave.get_state()
    first = slave.step(1e-2, 200)
    slave.set_state(state)
    slave.time = 9.6
    again = slave.step(1e-2, 200)
    np.testing.assert_array_equal(first, again)
    data = slave.serialize(state)
    restored = slave.deserialize(data)
    slave.set_state(restored)
    slave.time = 9.6
    np.testing.assert_array_equal(slave.step(1e-2, 200), first)
    with pytest.raises(fmpy.fmi1.FMICallException):
        slave.deserialize(data[:-1])
    assert any("bytes, expected" in m for m in slave.log)


@pytest.mark.parametrize("version", [2, 3])
def test_two_instances_with_different_parameters_are_independent(tmp_path, version):
    a = Slave(fmu_path("closed_loop", version), tmp_path).initialize()
    b = Slave(fmu_path("closed_loop", version), tmp_path).initialize(**{"base.v_max": 0.3, "supervisor.robust": True})
    rows_a, rows_b = [], []
    for _ in range(300):  # interleaved, 30 s each
        rows_a.append(a.step(0.1)[0])
        rows_b.append(b.step(0.1)[0])
    x = a.outputs.index("x_m")
    ref_a = mobarm.run("paper", duration_s=30.05, decimation=1000).pose[1:301, 0]
    ref_b = mobarm.run(mobarm.load_scenario("paper", base__v_max=0.3, supervisor__robust=True), duration_s=30.05,
                       decimation=1000).pose[1:301, 0]
    np.testing.assert_array_equal(np.array(rows_a)[:, x], ref_a)
    np.testing.assert_array_equal(np.array(rows_b)[:, x], ref_b)
    assert not np.array_equal(ref_a, ref_b)


def test_a_push_input_and_setpoints_drive_the_closed_loop(tmp_path):
    slave = Slave(fmu_path("closed_loop", 3), tmp_path).initialize(command_level="setpoints")
    slave.set(**{"command.wheel_ref_right_rad_s": 5.0, "command.wheel_ref_left_rad_s": 5.0})
    rows = slave.step(0.01, 200)
    speed = rows[-1, slave.outputs.index("wheel_speed_right_rad_s")]
    assert abs(speed - 5.0) < 0.05
    x_before = rows[-1, slave.outputs.index("x_m")]
    slave.set(push_dx_m=0.5)
    after = slave.step(1e-4, 1)[0]
    # The push acts from the next tick: one tick of driving plus the 0.5 m jump.
    assert 0.5 < after[slave.outputs.index("x_m")] - x_before < 0.5 + 1e-3


BAD = [
    ({"base.v_max": -1.0}, "base.v_max = -1"),
    ({"base.v_max": float("nan")}, "base.v_max = nan"),
    ({"wheel.b0": float("inf")}, "wheel.b0 = inf"),
    ({"dt": 0.0}, "dt = 0"),
    ({"sensors.encoder.slots": 2.5}, "sensors.encoder.slots"),
    ({"base.law": "fly"}, "base.law = 'fly': expected one of"),
    ({"command_level": "dance"}, "command_level = 'dance'"),
]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("values,message", BAD, ids=[m for _, m in BAD])
def test_a_bad_parameter_is_an_error_status_naming_it(tmp_path, version, values, message):
    slave = Slave(fmu_path("closed_loop", version), tmp_path)
    with pytest.raises(fmpy.fmi1.FMICallException):
        slave.set(**values)
    assert any(message in m for m in slave.log), slave.log


@pytest.mark.parametrize("version", [2, 3])
def test_bad_inputs_steps_and_files_are_error_statuses_never_a_crash(tmp_path, version):
    slave = Slave(fmu_path("closed_loop", version), tmp_path).initialize()
    for call, message in [
        (lambda: slave.set(**{"command.voltage_right_v": float("nan")}), "command.voltage_right_v = NaN"),
        (lambda: slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.5e-4),
         "must be a whole number of the internal step"),
        (lambda: slave.fmu.doStep(currentCommunicationPoint=5.0, communicationStepSize=1e-4), "the FMU is at 0"),
        (lambda: slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1.0), "must be > 0"),
        (lambda: slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-12),
         "must be a whole number of the internal step"),
        (lambda: slave.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=float("nan")), "must be > 0"),
        (lambda: slave.set(**{"base.v_max": 0.3}), "base.v_max is a fixed parameter"),
        (lambda: slave.set(**{"x_m": 1.0}), "x_m is an output"),
        (lambda: (slave.fmu.getFloat64 if version == 3 else slave.fmu.getReal)([99999]),
         "value reference 99999 is not a variable"),
    ]:
        with pytest.raises(fmpy.fmi1.FMICallException):
            call()
        assert message in slave.log[-1], (message, slave.log[-1:])
    slave.step(1e-2, 3)  # still usable after refused calls
    bad = Slave(fmu_path("closed_loop", version), tmp_path)
    with pytest.raises(fmpy.fmi1.FMICallException):
        bad.initialize(scenario_file=str(tmp_path / "missing.toml"))
    assert any("scenario_file" in m and "missing.toml" in m for m in bad.log), bad.log
    unreachable = tmp_path / "far.toml"
    unreachable.write_text("arm_targets = [[5.0, 0.0, 0.0]]\n")
    far = Slave(fmu_path("closed_loop", version), tmp_path)
    with pytest.raises(fmpy.fmi1.FMICallException):
        far.initialize(scenario_file=str(unreachable))
    assert any("arm_targets" in m for m in far.log), far.log


def test_a_scenario_file_parameter_is_read_first_and_fields_set_override_it(tmp_path):
    path = tmp_path / "slow.toml"
    path.write_text("[base]\nv_max = 0.2\nk_rho = 0.7\n")
    slave = Slave(fmu_path("closed_loop", 3), tmp_path).initialize(scenario_file=str(path), **{"base.v_max": 0.3})
    rows = slave.step(0.1, 100)
    ref = mobarm.run(mobarm.load_scenario(str(path), base__v_max=0.3), duration_s=10.05, decimation=1000)
    np.testing.assert_array_equal(rows[:, slave.outputs.index("x_m")], ref.pose[1:101, 0])


def test_the_cli_packs_the_same_fmus_from_the_package(tmp_path):
    from mobarm.cli import main

    assert main(["fmu", "--out", str(tmp_path)]) == 0
    for name in NAMES:
        ours, built = zipfile.ZipFile(tmp_path / name), zipfile.ZipFile(FMU_DIR / name)
        assert ours.read("modelDescription.xml") == built.read("modelDescription.xml")
        assert validate_fmu(str(tmp_path / name)) == []
    result = fmpy.simulate_fmu(str(tmp_path / "mobarm_closed_loop-fmi3.fmu"), stop_time=1.0, step_size=0.01,
                               output_interval=0.01)
    assert len(result) == 101


@pytest.mark.parametrize("version", [2, 3])
def test_the_closed_loop_fmu_runs_a_scenario_files_arm_path(tmp_path, version):
    """The FMU builds its robot from the scenario file as the library does: an arm path (here in
    the world frame, with a claw width) and the path's parameters as FMU parameters."""
    path = tmp_path / "path.toml"
    path.write_text('waypoints = [[0.0, 0.0], [0.3, 0.0]]\npushes = []\narm_targets = [[0.1, 0.05, 0.1]]\n'
                    'arm_path = [["line", 0.4, -0.05, 0.1], ["grip_width", 0.02], ["arc_centre", 0.4, 0.0, 0.2, '
                    '0.0, 0.0, 1.0, 0.5]]\n[path]\nframe = "world"\n')
    slave = Slave(fmu_path("closed_loop", version), tmp_path).initialize(scenario_file=str(path),
                                                                         **{"path.speed_m_s": 0.04})
    rows = slave.step(0.01, 1200)
    ref = mobarm.run(mobarm.load_scenario(str(path), path__speed_m_s=0.04), duration_s=12.05, decimation=100)
    assert ref.summary["final_mode"] == "done"
    columns = ref.columns()
    for name in ("ref_theta1_rad", "ref_gripper_rad", "tool_world_x_m", "tool_world_y_m", "tool_z_m"):
        np.testing.assert_allclose(rows[:, slave.outputs.index(name)], columns[name][1:1201], rtol=0, atol=1e-12,
                                   err_msg=name)
    # The path ran within the horizon: the gripper at the width's angle, the tool off the line's end.
    assert mobarm.jaw_width([rows[-1, slave.outputs.index("ref_gripper_rad")]])[0] == pytest.approx(0.02, abs=CLOSED_FORM_REL)
