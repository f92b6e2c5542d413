"""A study row's key (batch.Cell.key) covers everything its result depends on: every setting of
the scenario, of every section and every plugin table, the transport, the figure set and the
manifest of each plugin; the run's name alone (run.run_id) does not change it."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from etc_cosim.shell.batch import Cell, make_cell

# three trigger kinds, a law and an observer: each has its table in the settings
BASE = ["run.duration_s=0.01", "trigger.kind=dynamic", "trigger.kind_nu=deadband",
        "trigger.relative.sigma=0.3"]
CELL = make_cell({}, None, BASE, "memory")


def _leaves(value: Any, path: tuple = ()) -> Iterator[tuple]:
    """The path of every leaf of the settings; an empty list is a leaf too."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(value, list | tuple) and value:
        for i, v in enumerate(value):
            yield from _leaves(v, (*path, i))
    else:
        yield path


def _changed(value: Any) -> Any:
    if isinstance(value, bool):
        return not value
    if isinstance(value, int | float):
        return value + 1
    if isinstance(value, str):
        return value + "x"
    if isinstance(value, list | tuple):
        return [0.0]
    raise AssertionError(f"a setting of type {type(value).__name__}")


def _with(node: Any, path: tuple) -> Any:
    """A copy of `node` with the leaf at `path` changed (tuples stay tuples)."""
    if not path:
        return _changed(node)
    if isinstance(node, dict):
        return {**node, path[0]: _with(node[path[0]], path[1:])}
    items = list(node)
    items[path[0]] = _with(items[path[0]], path[1:])
    return type(node)(items)


def _cell(**change) -> Cell:
    fields = {"params": CELL.params, "settings": CELL.settings, "transport": CELL.transport,
              "figures": CELL.figures, "plugins": CELL.plugins, **change}
    return Cell(**fields)


LEAVES = [p for p in _leaves(CELL.settings) if p != ("run", "run_id")]


def test_the_settings_hold_every_section_and_the_tables_of_the_plugins():
    assert set(CELL.settings) == {"run", "arm", "initial", "trajectory", "disturbance",
                                  "observer", "control", "trigger", "impair", "safety", "faults",
                                  "actuator", "sensor", "network", "fleet", "sweep", "compare",
                                  "montecarlo"}
    for section, table in (("trigger", "dynamic"), ("trigger", "deadband"),
                           ("trigger", "relative"), ("control", "fixed_time"),
                           ("observer", "fixed_time")):
        assert isinstance(CELL.settings[section][table], dict), (section, table)
    assert len(LEAVES) > 100


@pytest.mark.parametrize("path", LEAVES, ids=lambda p: ".".join(map(str, p)))
def test_every_setting_changes_the_key(path):
    assert _cell(settings=_with(CELL.settings, path)).key != CELL.key


def test_the_run_id_alone_does_not_change_the_key():
    renamed = {**CELL.settings, "run": {**CELL.settings["run"], "run_id": "another-name"}}
    assert _cell(settings=renamed).key == CELL.key
    assert make_cell({}, None, [*BASE, 'run.run_id="other"'], "memory").key == CELL.key


@pytest.mark.parametrize("setting", [
    "run.period_s=0.002", "run.substeps=2", "arm.g=9.8", "initial.q=[0.2, 0.1]",
    "trajectory.offset=[0.0, 0.1]", "disturbance.c_ratio=0.3", "observer.fixed_time.gamma=0.6",
    "control.brake_kd=21", "control.fixed_time.k1=1.5", "trigger.resend_after=5",
    "trigger.dynamic.theta=9", "trigger.deadband.delta_nu=0.2", "trigger.relative.sigma=0.4",
    "impair.sample.loss=0.1", "safety.max_abs_q=50", "faults.controller_away_s=[0.001, 0.002]",
    'sweep.vary=["run.substeps=1,2"]', "compare.settle_s=5", "montecarlo.seed=3",
    'network.model="can"', "fleet.arms=2",
])
def test_a_setting_changed_from_the_command_line_changes_the_key(setting):
    assert make_cell({}, None, [*BASE, setting], "memory").key != CELL.key


def test_the_transport_and_the_figure_set_change_the_key():
    keys = {CELL.key, _cell(transport="zenoh").key, _cell(figures="compare").key,
            _cell(transport="zenoh", figures="compare").key}
    assert len(keys) == 4


@pytest.mark.parametrize("field", ["kind", "name", "target", "distribution", "version", "digest"])
def test_each_field_of_each_plugins_manifest_changes_the_key(field):
    for i in range(len(CELL.plugins)):
        plugins = list(CELL.plugins)
        plugins[i] = {**plugins[i], field: plugins[i][field] + "x"}
        assert _cell(plugins=tuple(plugins)).key != CELL.key, (i, field)
    assert _cell(plugins=CELL.plugins[:-1]).key != CELL.key


def test_what_the_table_shows_is_not_part_of_the_key():
    assert _cell(params={"run": 3}).key == CELL.key


def test_the_cell_carries_the_manifest_of_every_plugin_it_runs():
    assert [(p["kind"], p["name"], p["distribution"]) for p in CELL.plugins] == [
        ("trigger", "dynamic", "etc-cosim"), ("trigger", "deadband", "etc-cosim"),
        ("law", "fixed_time", "etc-cosim"), ("observer", "fixed_time", "etc-cosim")]
    assert all(len(p["digest"]) == 16 and p["version"] for p in CELL.plugins)
