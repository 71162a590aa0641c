"""Generated motions are BVH files with the source skeleton that import back through
``motionlog import``, and sessions with provenance; bad input is one line, exit 2."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
import torch

from motionlog.augment.bvh_writer import bvh_text, hierarchy_text, write_bvh
from motionlog.augment.train import MotionGenerator
from motionlog.capture.importers.bvh import (
    LENGTH_UNITS,
    detect_unit,
    forward_kinematics,
    parse_bvh,
)
from motionlog.cli import main
from motionlog.schemas.log import LogReader
from tests.augment.clips import wave_clip
from tests.conftest import MOTIONLOG

torch.set_num_threads(1)

REGIONS = """
[defaults]
left_joint = "UpperLeg_L"
right_joint = "UpperLeg_R"
limit_margin_deg = 20.0

[[wave.effector]]
joint = "Hand_L"
chain = ["Shoulder_L", "UpperArm_L", "LowerArm_L"]
keyframe = "highest"
forward = [-0.05, 0.05]
up = [-0.05, 0.05]
left = [-0.05, 0.05]
"""


def run_cli(*argv: str) -> None:
    with pytest.raises(SystemExit) as exc:
        main([str(a) for a in argv])
    assert exc.value.code == 0


def inputs(tmp_path, k: int = 3) -> list:
    paths = []
    for i in range(k):
        clip = wave_clip(i, frames=30 + 4 * i, name=f"wave_{i}")
        paths.append(write_bvh(clip.bvh, tmp_path / f"wave_{i}.bvh"))
    return paths


def assert_imports_back(bvh_path, tmp_path, source_hierarchy: str) -> None:
    """``motionlog import`` reads the file; joints = FK of the written values, same skeleton."""
    back = tmp_path / (bvh_path.stem + "_reimported.mcap")
    run_cli("import", bvh_path, "-o", back)
    bvh = parse_bvh(bvh_path)
    assert bvh.hierarchy_text == source_hierarchy
    with LogReader(back) as log:
        joints = log.channel("/mocap/joints")["positions"]
    fk = forward_kinematics(bvh) * LENGTH_UNITS[detect_unit(bvh) or "cm"]
    assert joints.shape == fk.shape
    assert np.allclose(joints, fk, atol=1e-6)


def test_bvh_writer_round_trip_is_exact(tmp_path):
    clip = wave_clip(0, frames=12)
    back = parse_bvh(write_bvh(clip.bvh, tmp_path / "a.bvh"))
    assert back.hierarchy_text == clip.bvh.hierarchy_text
    assert np.allclose(back.values, clip.bvh.values, atol=1e-6)
    assert back.frame_time == pytest.approx(clip.bvh.frame_time)
    # a hierarchy written from the joints alone parses to the same skeleton
    b = clip.bvh
    plain = type(b)(b.joints, b.frame_time, b.values, hierarchy_text(b.joints))
    regenerated = parse_bvh("b.bvh", text=bvh_text(plain))
    assert [(j.name, j.parent, j.channels) for j in regenerated.joints] == [
        (j.name, j.parent, j.channels) for j in clip.bvh.joints
    ]


def test_augment_time_and_ik_write_bvh_and_sessions_that_import_back(tmp_path):
    src = inputs(tmp_path)
    hier = parse_bvh(src[0]).hierarchy_text
    out = tmp_path / "out"
    run_cli("augment", "time", *src, "-o", out, "--n", "2", "--seed", "1")
    regions = tmp_path / "regions.toml"
    regions.write_text(REGIONS)
    run_cli("augment", "ik", *src, "-o", out, "--n", "2", "--content", "wave",
            "--regions", regions, "--time-scaling")  # fmt: skip
    rows = json.loads((out / "augment.json").read_text())
    assert [r["method"] for r in rows] == ["time", "time", "ik+time", "ik+time"]
    for r in rows:
        assert r["sources"] and r["sources"][0].startswith("wave_")
        assert_imports_back(out / r["bvh"], tmp_path, hier)
        with LogReader(out / r["session"]) as log:
            meta = log.metadata()
            n = len(log.channel("/mocap/joints").log_time)
        assert meta["motionlog.augment"]["method"] == r["method"]
        assert meta["motionlog.augment"]["sources"] == r["sources"]
        assert meta["motionlog.session"]["source"] == "augment"
        assert n == r["frames"]
    # the viewer opens a generated session like any other
    rrd = tmp_path / "view.rrd"
    run_cli("view", out / rows[0]["session"], "-o", rrd)
    import rerun as rr

    rows_seen = sum(c.num_rows for c in rr.chunk.RrdReader(rrd).stream() if "mocap" in
                    c.entity_path and not c.is_static)  # fmt: skip
    assert rows_seen >= rows[0]["frames"]
    t = rows[0]["parameters"]["time_factor"]
    assert 0.9 <= t <= 1.1
    assert rows[0]["frames"] == round(parse_bvh(src[0]).values.shape[0] * t)
    for e in rows[2]["parameters"]["effectors"]:  # targets beyond reach are logged, not hidden
        assert e["effector"] == "Hand_L" and np.isfinite(e["max_error_mm"])
        assert 0 <= e["keyframe"] < parse_bvh(src[0]).values.shape[0]


def test_augment_vae_from_a_trained_model_imports_back(tmp_path):
    src = inputs(tmp_path, 4)
    model = tmp_path / "vae.pt"
    run_cli("train", "augment", *src, "-o", model, "--epochs", "2", "--frames", "12")
    assert (tmp_path / "vae.losses.png").read_bytes()[:4] == b"\x89PNG"
    out = tmp_path / "gen"
    run_cli("augment", "vae", "-o", out, "--model", model, "--n", "2")
    rows = json.loads((out / "augment.json").read_text())
    assert len(rows) == 2
    for r in rows:
        assert r["method"] == "vae" and r["parameters"]["near_sampling"] is True
        assert len(r["sources"]) == 2
        assert r["model"]["sha256"] and r["model"]["train_files"] == [p.name for p in src]
        assert_imports_back(out / r["bvh"], tmp_path, parse_bvh(src[0]).hierarchy_text)
    assert MotionGenerator.load(model).meta_["params"]["epochs"] == 2


def test_augment_bandai_clip_imports_back_with_its_skeleton(shared_data, tmp_path):
    clip = shared_data / "bvh/bandai/dataset-2/dataset-2_raise-up-both-hands_normal_001.bvh"
    out = tmp_path / "bandai"
    run_cli("augment", "ik", clip, "-o", out, "--n", "1", "--no-sessions")
    row = json.loads((out / "augment.json").read_text())[0]
    assert row["content"] == "raise-up-both-hands"
    assert row["licence"].startswith("CC BY-NC 4.0")
    assert_imports_back(out / row["bvh"], tmp_path, parse_bvh(clip).hierarchy_text)


def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\nROOT A\n{\n")
    res = subprocess.run([*MOTIONLOG, "augment", "time", str(bad), "-o", str(tmp_path / "o")],
                         capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "bad.bvh" in res.stderr
    assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit) as exc:
        main(["augment", "ik", *map(str, inputs(tmp_path)), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "--content" in err and err.count("\n") == 1
