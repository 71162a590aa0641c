"""A lab's own package adds a processor and a view route through entry points: the example
in tests/plugin_pkg is pip-installed (into a folder of its own, put on PYTHONPATH) and
replayed through, over the bus and in-process."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from motionlog.schemas.log import LogReader

from .logs import ROOT, replay_record, write_log

PKG = ROOT / "tests" / "plugin_pkg"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    target = tmp_path_factory.mktemp("site")
    res = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
         "--no-index", "--target", str(target), str(PKG)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert list(target.glob("motionlog_example_plugin-*.dist-info"))
    return target


def run(site, *args, timeout=120):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), str(site)]))
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout)  # fmt: skip


def test_plugin_processor_is_listed_replayed_and_drawn(site, tmp_path):
    listed = run(site, "-m", "motionlog", "processors")
    assert listed.returncode == 0, listed.stderr
    assert "example.acc_norm (v1)" in listed.stdout
    src = write_log(tmp_path / "in.mcap", seconds=1.0, seed=5)
    bus, local = tmp_path / "bus.mcap", tmp_path / "local.mcap"
    res = run(site, "-m", "motionlog", "replay", str(src), "-o", str(bus), "--max",
              "--processors", "example.acc_norm", "--prefix", "test/plugin")  # fmt: skip
    assert res.returncode == 0, res.stderr
    res = run(site, "-m", "motionlog", "process", "example.acc_norm", "--in", str(src),
              "-o", str(local))  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert local.read_bytes() == bus.read_bytes()
    with LogReader(bus) as r:
        acc = r.channel("/imu/pelvis")["linear_acceleration"]
        norm = r.channel("/example/acc_norm")
        prov = r.metadata()["motionlog.processor.example.acc_norm"]
    assert np.allclose(norm["values"][:, 0], np.linalg.norm(acc, axis=1) - 9.81)
    assert prov["class"] == "motionlog_example.acc_norm:AccelerationNorm"
    assert replay_record(bus)["partial"] is False
    code = (
        "from motionlog.replay.view_routes import routes; r = routes(); "
        "assert r[0].prefix == '/example/', r[0]; print(len(r))"
    )
    res = run(site, "-c", code)
    assert res.returncode == 0, res.stderr
