"""Bad [network] and [fleet] settings: exit 2 with the field and the value named, before any
process starts, never a traceback; from --set and from a scenario file alike."""

from __future__ import annotations

import subprocess

import pytest

from etc_cosim.shell.cli import main
from etc_cosim.shell.launch import ETC_COSIM

CAN, ETH, TDMA = 'network.model="can"', 'network.model="ethernet"', 'network.model="tdma"'
BAD = [
    ([CAN, "network.bit_rate=0"], "network.bit_rate = 0.0: must be > 0"),
    ([CAN, "network.bit_rate=-125e3"], "network.bit_rate = -125000.0: must be > 0"),
    ([ETH, "network.bit_rate=0"], "network.bit_rate = 0.0"),
    ([TDMA, "network.bit_rate=-1"], "network.bit_rate = -1.0"),
    ([CAN, 'network.bit_rate="fast"'], "network.bit_rate = 'fast'"),
    ([CAN, "network.queue_depth=0"], "network.queue_depth = 0: must be >= 1"),
    ([ETH, "network.queue_depth=-3"], "network.queue_depth = -3"),
    ([TDMA, "network.queue_depth=0"], "network.queue_depth = 0"),
    ([ETH, "network.port_depth=0"], "network.port_depth = 0"),
    (['network.model="token-ring"'], "network.model = 'token-ring': unknown network model"),
    ([CAN, 'network.queue_policy="lifo"'], "network.queue_policy = 'lifo'"),
    ([CAN, 'network.priority="random"'], "network.priority = 'random'"),
    ([CAN, "network.id_bits=12"], "network.id_bits = 12"),
    ([CAN, "network.loss=1.0"], "network.loss = 1.0"),
    ([CAN, "network.wings=2"], "network.wings = 2: not a setting of the 'can' network model"),
    (["network.bit_rate=1e6"], "network.bit_rate = 1000000.0: not a setting of the 'ideal'"),
    (['network.links=["measurement"]'], "network.links = ('measurement',)"),
    (['network.controllers="cloud"'], "network.controllers = 'cloud'"),
    (["fleet.arms=-1"], "fleet.arms = -1"),
    (['fleet.phases="random"'], "fleet.phases = 'random'"),
    (['fleet.initial="zero"'], "fleet.initial = 'zero'"),
    (['trigger.kind="periodic"', "trigger.periodic.period_samples=4",
      "trigger.periodic.offset_samples=4"], "trigger.periodic.offset_samples = 4"),
    # a schedule that leaves a node without a slot: every sending node must own one
    ([TDMA, 'network.schedule=["arm0/plant", "-"]'],
     "network.schedule = ('arm0/plant', '-'): leaves node 'arm0/controller' without a slot"),
    ([TDMA, "fleet.arms=2", 'network.schedule=["arm0/plant", "arm0/controller", '
      '"arm1/plant"]'], "leaves node 'arm1/controller' without a slot"),
    ([TDMA, 'network.schedule=["arm0/plant", "arm0/controller", "arm7/plant"]'],
     "names 'arm7/plant', not a node of the flows"),
    ([TDMA, "network.slot_s=1e-6"], "network.slot_s = 1e-06"),
    ([CAN, "impair.sample.loss=0.1"], "impair.sample.loss = 0.1"),
]


@pytest.mark.parametrize(("sets", "named"), BAD, ids=[b[1][:40] for b in BAD])
def test_a_bad_network_setting_exits_2_naming_field_and_value(capsys, sets, named):
    argv = ["run", "--transport", "memory", "--quiet", "--set", "run.duration_s=0.01"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert named in err, err
    assert err.startswith("etc-cosim: bad scenario: ") and "Traceback" not in err


@pytest.mark.parametrize(("table", "named"), [
    ('model = "can"\nbit_rate = 0', "network.bit_rate = 0.0: must be > 0"),
    ('model = "ethernet"\nqueue_depth = 0', "network.queue_depth = 0: must be >= 1"),
    ('model = "tdma"\nschedule = ["arm0/controller"]', "leaves node 'arm0/plant' without"),
    ('model = "wifi"', "network.model = 'wifi'"),
    ('model = "can"\nqueue_policy = "random"', "network.queue_policy = 'random'"),
])
def test_the_real_command_refuses_a_bad_network_table_in_a_scenario_file(tmp_path, table,
                                                                        named):
    path = tmp_path / "bad.toml"
    path.write_text(f"[run]\nduration_s = 0.01\n\n[network]\n{table}\n")
    res = subprocess.run([*ETC_COSIM, "run", "--transport", "memory", "--quiet",
                          "--scenario", str(path)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    assert named in res.stderr and "Traceback" not in res.stderr
