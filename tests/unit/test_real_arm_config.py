"""The settings of a real arm's actuators and sensors: off by default, bad values refused naming
the field (exit 2 on the command line), before anything runs."""

from __future__ import annotations

import pytest

from etc_cosim import config
from etc_cosim.plant.trace import COLUMNS
from etc_cosim.shell import wiring
from etc_cosim.shell.cli import main
from etc_cosim.shell.reference import run_memory


def test_every_new_model_is_off_by_default():
    sc = config.load()
    assert not sc.actuator.limited and not sc.sensor.active and not sc.arm.urdf_limits
    assert sc.actuator.resync_ramp_s == 0.0 and sc.control.on_controller_loss == "brake"
    assert wiring.torque_limits(sc, wiring.arm_model(sc)) is None
    assert wiring.readout(sc) is None


def test_off_by_default_the_report_and_the_trace_hold_what_they_always_held():
    """No limit, no noise: no key of theirs in the report, no column of readings in the trace
    (the default run's outputs stay byte for byte those of a tree without them)."""
    out = run_memory(config.load(None, ["run.duration_s=0.05"]))
    rep = out.report
    assert "limits" not in rep and "sensor" not in rep
    assert set(rep["torque"]) == {"max_abs"}
    assert not [k for k in rep["plant"] if k.startswith("tau_")]
    assert set(out.trace) == {"t", *COLUMNS}


@pytest.mark.parametrize(("setting", "named"), [
    ("actuator.tau_max=-1", "actuator.tau_max = -1.0"),
    ("actuator.tau_max=nan", "actuator.tau_max = nan"),
    ("actuator.tau_max=[20.0, nan]", "actuator.tau_max[1] = nan"),
    ("actuator.tau_max=[20.0, -5.0]", "actuator.tau_max = (20.0, -5.0)"),
    ("actuator.tau_max=[20.0]", "actuator.tau_max = (20.0,): needs one entry per joint"),
    ("actuator.tau_max=inf", "actuator.tau_max = inf"),
    ("actuator.tau_rate_max=-100", "actuator.tau_rate_max = -100.0"),
    ("actuator.resync_ramp_s=-0.1", "actuator.resync_ramp_s = -0.1"),
    ("actuator.resync_ramp_s=nan", "actuator.resync_ramp_s = nan"),
    ("sensor.q_noise=-1e-4", "sensor.q_noise = -0.0001"),
    ("sensor.q_noise=2.0", "sensor.q_noise = 2.0: entries must be in [0, 1] rad"),
    ("sensor.qd_noise=[0.0, 11.0]", "sensor.qd_noise = (0.0, 11.0)"),
    ("sensor.qdd_noise=nan", "sensor.qdd_noise = nan"),
    ("sensor.q_resolution=-1e-5", "sensor.q_resolution = -1e-05"),
    ("sensor.q_noise=[1e-4, 1e-4, 1e-4]", "needs one entry per joint"),
    ("sensor.seed=-1", "sensor.seed = -1"),
    ("arm.urdf_limits=true", "arm.urdf_limits = True: only for arm.model = 'urdf'"),
])
def test_a_bad_limit_or_noise_level_is_refused_naming_the_field(setting, named):
    with pytest.raises(config.ConfigError) as exc:
        config.load(None, [setting])
    assert named in str(exc.value)


@pytest.mark.parametrize(("setting", "named"), [
    ("actuator.tau_max=-1", "actuator.tau_max = -1.0"),
    ("actuator.tau_max=[20.0, nan]", "actuator.tau_max[1] = nan"),
    ("actuator.tau_rate_max=nan", "actuator.tau_rate_max = nan"),
    ("sensor.q_noise=5", "sensor.q_noise = 5.0"),
    ("sensor.qdd_noise=-0.1", "sensor.qdd_noise = -0.1"),
])
def test_the_command_line_refuses_them_with_exit_2(capsys, setting, named):
    assert main(["run", "--transport", "memory", "--set", setting]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err


def test_a_scenario_file_with_a_bad_limit_is_refused_with_exit_2(capsys, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[actuator]\ntau_max = [20.0, -3.0]\n")
    assert main(["run", "--transport", "memory", "--scenario", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "actuator.tau_max = (20.0, -3.0)" in err and "Traceback" not in err


def test_zero_is_no_limit_and_limits_are_per_joint():
    sc = config.load(None, ["actuator.tau_max=[30.0, 0.0]", "actuator.tau_rate_max=1000"])
    lim = wiring.torque_limits(sc, wiring.arm_model(sc))
    assert lim is not None and lim.tau_max == (30.0, float("inf"))
    assert lim.rate_max == (1000.0, 1000.0)
