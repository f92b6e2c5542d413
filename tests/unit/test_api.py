"""The Python API is what its reference page says, and takes its settings as a mapping or as
KEY=VALUE strings."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import etc_cosim
from etc_cosim.shell import api

DOC = Path(__file__).parents[2] / "docs" / "api.md"


def test_the_exported_names_are_exactly_those_the_api_page_documents():
    section = DOC.read_text().split("## Running scenarios from Python")[1].split("\n## ")[0]
    documented = re.findall(r"^::: etc_cosim\.(\w+)$", section, flags=re.M)
    assert sorted(documented) == sorted(etc_cosim.__all__)
    assert sorted(api.__all__) == sorted(etc_cosim.__all__)
    for name in etc_cosim.__all__:
        assert getattr(etc_cosim, name) is getattr(api, name), name
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        _ = etc_cosim.nothing


def test_overrides_as_a_mapping_or_as_strings_load_the_same_scenario():
    a = etc_cosim.load(None, {"run.duration_s": 5.0, "trigger.paper.rho_p": [0.2, 0.3],
                              "arm.model": "two_link", "trigger.etc": False})
    b = etc_cosim.load(None, ["run.duration_s=5", "trigger.paper.rho_p=[0.2, 0.3]",
                              'arm.model="two_link"', "trigger.etc=false"])
    assert a == b and a.trigger.tables["paper"].rho_p == (0.2, 0.3) and not a.trigger.etc
    with pytest.raises(etc_cosim.ConfigError, match="expected a mapping or a list"):
        etc_cosim.load(None, "run.duration_s=5")
    moved = r"trigger\.sigma = 0\.3: this setting has moved"
    with pytest.raises(etc_cosim.ConfigError, match=moved):
        etc_cosim.load(None, {"trigger.sigma": 0.3})


def test_a_run_on_an_unknown_transport_or_a_memory_realtime_run_is_refused():
    with pytest.raises(etc_cosim.ConfigError, match="transport = 'carrier-pigeon'"):
        etc_cosim.run(overrides={"run.duration_s": 0.01}, transport="carrier-pigeon")
    with pytest.raises(etc_cosim.ConfigError, match="clock = 'realtime'"):
        etc_cosim.run(overrides={"run.duration_s": 0.01}, clock="realtime")


@pytest.mark.parametrize("noisy", [False, True], ids=["exact", "noisy sensors"])
def test_the_trace_as_a_dataset_has_every_quantity_with_its_unit_and_as_a_frame_too(noisy):
    sets = {"run.duration_s": 0.05, **({"sensor.q_noise": 1e-4} if noisy else {})}
    r = etc_cosim.run(overrides=sets)
    ds = r.dataset()
    traced = sorted(set(r.trace) - {"t"})     # the readings are traced only when not exact
    assert ("q_meas" in traced) == noisy and set(traced) <= set(api.UNITS)
    assert sorted(ds.data_vars) == traced
    for name, var in ds.data_vars.items():
        assert var.dims == ("time", "joint") and var.attrs["units"] == api.UNITS[name]
        assert (var.values == r.trace[name]).all()
    assert ds.time.attrs["units"] == "s" and list(ds.joint_name.values) == ["joint1", "joint2"]
    assert (ds.time.values == r.trace["t"]).all() and ds.sizes["time"] == 50
    frame = r.frame()
    assert frame.shape == (50, 2 * len(traced))
    assert (frame["tau_2"].to_numpy() == r.trace["tau"][:, 1]).all()
    assert frame.index.name == "time_s"
