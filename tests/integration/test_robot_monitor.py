"""The monitor draws a URDF arm in 3-D: a short Panda run over Zenoh recorded to .rrd holds the
URDF's links, one transform per sample per controlled joint, animated from the measured q."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import cli, load_run

pytestmark = [pytest.mark.xdist_group("robot_monitor"),   # its module fixtures: once, on one worker
              pytest.mark.slow]

pa = pytest.importorskip("etc_cosim.core.pinocchio_arm")   # the robots extra
rr_chunk = pytest.importorskip("rerun.chunk")
Rotation = pytest.importorskip("scipy.spatial.transform").Rotation

PANDA = Path(__file__).parents[2] / "scenarios" / "panda.toml"


def _read(path: Path) -> tuple[Counter, set[str], dict[str, list]]:
    """Non-static rows per entity, static entities, and the record batches of joint transforms."""
    rows: Counter = Counter()
    static: set[str] = set()
    joints: dict[str, list] = {}
    for chunk in rr_chunk.RrdReader(str(path)).stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
            continue
        rows[chunk.entity_path] += chunk.num_rows
        if chunk.entity_path.startswith("/robot/joints/"):
            joints.setdefault(chunk.entity_path.rsplit("/", 1)[1], []).append(
                chunk.to_record_batch())
    return rows, static, joints


@pytest.fixture(scope="module")
def panda_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("panda_rrd")
    rrd = tmp / "panda.rrd"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("HOME", str(tmp))        # no Rerun settings in the real home
        cli("run", "--scenario", str(PANDA), "--set", "run.duration_s=0.5", "--rerun-save",
            str(rrd), "--quiet", "--json", str(tmp / "r.json"), "--trace", str(tmp / "r.npz"))
    rep, trace = load_run(tmp, "r")
    return rrd, rep, trace


def test_the_recording_holds_every_visual_link_of_the_urdf(panda_run):
    rrd, _, _ = panda_run
    _, static, _ = _read(rrd)
    urdf = ET.parse(pa.robot_urdf("panda")[0]).getroot()
    visual = [link.get("name") for link in urdf.iter("link") if link.find("visual") is not None]
    assert len(visual) >= 10
    for name in visual:
        assert f"/robot/{urdf.get('name')}/visual_geometries/{name}/visual_0" in static, name


def test_one_transform_per_sample_per_controlled_joint(panda_run):
    rrd, rep, _ = panda_run
    rows, _, _ = _read(rrd)
    samples = rep["samples"][0]
    assert rep["arm"]["joints"] == [f"panda_joint{i}" for i in range(1, 8)]
    for name in rep["arm"]["joints"]:
        assert rows[f"/robot/joints/{name}"] == samples, name
    assert not any(p.startswith("/robot/joints/panda_finger") for p in rows)   # locked
    assert rows["/robot/tool"] == samples
    assert rows["/robot/desired_tool"] == samples


def test_the_joint_transforms_turn_each_joint_by_the_measured_angle(panda_run):
    """Independently of Rerun: the URDF's origin rotation times the rotation by q about the
    joint's axis, sample by sample (float32 in the recording)."""
    rrd, rep, trace = panda_run
    _, _, joints = _read(rrd)
    urdf = ET.parse(pa.robot_urdf("panda")[0]).getroot()
    by_name = {j.get("name"): j for j in urdf.iter("joint")}
    for col, name in enumerate(rep["arm"]["joints"]):
        j = by_name[name]
        rpy = [float(x) for x in j.find("origin").get("rpy", "0 0 0").split()]
        axis = np.array([float(x) for x in j.find("axis").get("xyz").split()])
        for batch in joints[name]:
            ks = batch.column("sample").to_numpy()
            quats = np.array([row[0] for row in batch.column("Transform3D:quaternion")
                              .to_pylist()])
            want = (Rotation.from_euler("xyz", rpy)
                    * Rotation.from_rotvec(np.outer(trace["q"][ks, col], axis)))
            got = Rotation.from_quat(quats)            # x, y, z, w
            assert (want.inv() * got).magnitude().max() < 1e-5, name
