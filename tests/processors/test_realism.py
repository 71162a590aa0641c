"""Realism autoencoder, speed-limit filter, streaming MEMD, keyframes (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from motionlog.processors.memd_stream import MemdStream
from motionlog.processors.realism_model import RealismModel, Windows, save_model, train
from motionlog.processors.realism_synth import load_keyframes, speed_limit_filter
from motionlog.schemas.errors import MotionlogError

FS = 60.0


def synthetic_windows(n_clips: int = 12, per_clip: int = 3, dof: int = 4, seed: int = 0):
    """B: slow random sines; R: a fixed local function of B (its scaled velocity), so the
    mapping B -> R is learnable and identical on held-out clips."""
    rng = np.random.default_rng(seed)
    t = np.arange(240) / FS
    bs, rs, clip = [], [], []
    for c in range(n_clips):
        for _ in range(per_clip):
            f = rng.uniform(0.3, 1.2, dof)
            b = rng.uniform(0.2, 1.0, dof) * np.sin(
                2 * np.pi * f * t[:, None] + rng.uniform(0, 6, dof)
            )
            bs.append(b)
            rs.append(0.05 * np.gradient(b, axis=0) * FS)
            clip.append(c)
    names = [f"j{k}" for k in range(dof)]
    return Windows(
        np.array(bs), np.array(rs), np.array(clip), [f"c{k}" for k in range(n_clips)], names
    )


def test_few_epochs_lower_the_test_loss_and_model_round_trips(tmp_path):
    import torch

    torch.set_num_threads(1)
    w = synthetic_windows(per_clip=2)
    res = train(w, epochs=4, lr=3e-3, batch_size=4, test_fraction=0.25, hidden=16)
    first, last = res.history[0], res.history[-1]
    assert res.n_test == 6 and res.n_train == 18  # 3 of 12 clips held out, whole clips
    assert last["test"] < 0.7 * first["test"]
    assert last["test"] < res.zero_test
    path = tmp_path / "m.pt"
    save_model(path, res, w.joint_names, {"licence": "test data", "test_loss": last["test"]})
    model = RealismModel.load(path)
    assert model.metadata["licence"] == "test data" and len(model.sha256) == 64
    r = model.predict(w.basic[0])
    assert r.shape == (240, 4)
    want = w.realistic[0]
    assert np.mean((r - want) ** 2) < np.mean(want**2)


def test_deep_variant_and_explicit_held_out_clips_round_trip(tmp_path):
    import torch

    torch.set_num_threads(1)
    w = synthetic_windows(per_clip=1)
    held = np.zeros(len(w.clips), dtype=bool)
    held[[0, 5]] = True  # a validation split given by the caller replaces the seeded one
    res = train(w, epochs=2, lr=3e-3, batch_size=4, hidden=16, arch="deep", held_out=held)
    assert res.n_test == 2 and res.n_train == 10
    path = tmp_path / "deep.pt"
    save_model(path, res, w.joint_names, {"licence": "test data"})
    model = RealismModel.load(path)
    assert len(model.network) == len(res.network)  # the dilated conv came back
    with torch.no_grad():
        want = res.network(torch.from_numpy(np.zeros((1, 4, 240), dtype=np.float32)))
    x = np.zeros((240, 4)) * model.norm.b_std + model.norm.b_mean
    assert np.allclose(model.predict(x), want[0].numpy().T * model.norm.r_std, atol=1e-6)
    with pytest.raises(MotionlogError, match="arch"):
        train(w, epochs=1, arch="wide")


def test_merge_and_select_keep_windows_with_their_clips():
    from motionlog.processors.realism_data import merge_windows, select_clips

    a, b = synthetic_windows(n_clips=3, per_clip=2), synthetic_windows(n_clips=2, seed=1)
    w = merge_windows([a, b])
    assert len(w.clips) == 5 and list(w.clip) == [0, 0, 1, 1, 2, 2, 3, 3, 3, 4, 4, 4]
    keep = np.array([False, True, False, True, False])
    s = select_clips(w, keep)
    assert s.clips == [w.clips[1], w.clips[3]] and list(s.clip) == [0, 0, 1, 1, 1]
    assert np.array_equal(s.basic[2], b.basic[0]) and np.array_equal(s.realistic[1], a.realistic[3])


def test_augmented_windows_only_train_and_the_test_is_the_held_out_clips_as_recorded():
    import torch

    from motionlog.processors.realism_data import add_windows, select_clips

    torch.set_num_threads(1)
    w = synthetic_windows(per_clip=1)  # 12 clips, one window each
    held = np.zeros(len(w.clips), dtype=bool)
    held[[0, 5]] = True
    e = synthetic_windows(per_clip=1, seed=2)
    extra = Windows(e.basic.copy(), e.realistic, e.clip, w.clips, w.joint_names,
                    variant=np.zeros(12, dtype=np.int64), variants=["mirror"])  # fmt: skip
    extra.basic[held] = np.nan  # a held-out clip's augmented window, used anywhere, poisons it
    a = add_windows(w, extra)
    assert a.variants == ["", "mirror"] and list(a.original) == [True] * 12 + [False] * 12
    res = train(a, epochs=1, lr=3e-3, batch_size=4, hidden=16, held_out=held)
    assert res.n_test == 2 and res.n_train == 20  # 10 fit clips twice; held-out as recorded
    assert np.isfinite([[h["train"], h["test"]] for h in res.history]).all()
    assert np.isfinite(res.norm.b_mean).all()
    only = select_clips(a, np.ones(12, dtype=bool), variants=[""])
    assert np.array_equal(only.basic, w.basic) and only.original.all()


def test_variant_specs_and_windows_cache_round_trip(tmp_path):
    from motionlog.processors.realism_data import (
        Variant,
        add_windows,
        load_windows,
        save_windows,
    )

    v = Variant.parse("mirror+time0.8-1.25+offset60")
    assert v == Variant(True, (0.8, 1.25), 60)
    f = v.factor("a/clip_001.bvh")
    assert 0.8 <= f <= 1.25 and f == v.factor("b/clip_001.bvh")  # one draw per clip name
    assert f != v.factor("a/clip_002.bvh") and Variant.parse("time0.5").factor("x") == 0.5
    for bad in ("flip", "time", "timex", "time2-1", "offset240", "time8"):
        with pytest.raises(MotionlogError, match="augment"):
            Variant.parse(bad)
    w = synthetic_windows(n_clips=3, per_clip=1)
    e = Windows(w.basic + 1, w.realistic, w.clip, w.clips, w.joint_names,
                variant=np.zeros(3, dtype=np.int64), variants=["time0.8"])  # fmt: skip
    save_windows(tmp_path / "w.npz", add_windows(w, e))
    back = load_windows(tmp_path / "w.npz")
    assert back.variants == ["", "time0.8"] and list(back.variant) == [0, 0, 0, 1, 1, 1]
    assert np.allclose(back.basic[3:], w.basic + 1, atol=1e-6)


def test_mirrored_time_scaled_clip_windows_reconstruct_the_changed_motion(shared_data):
    from motionlog.processors.motion_windows import resample, window_starts
    from motionlog.processors.realism_data import _clip_windows, clip_angles

    path = str(shared_data / "bvh/bandai/dataset-1/dataset-1_walk_normal_001.bvh")
    x, names = clip_angles(path)
    xm, _ = clip_angles(path, mirror=True)
    i, j = names.index("l_knee_bend"), names.index("r_knee_bend")
    assert np.allclose(xm[:, i], x[:, j], atol=1e-9) and not np.allclose(xm, x, atol=1e-3)
    y = resample(xm, 40.0)  # time1.5: 1.5 times as long
    assert abs(len(y) - 1.5 * len(x)) <= 2
    _, _, b, r = _clip_windows((path, 8, "mirror+time1.5"))
    starts = window_starts(len(y))
    assert len(b) == len(starts) > len(window_starts(len(x)))
    assert np.abs(b + r - np.stack([y[s : s + 240] for s in starts])).max() < 1e-9
    _, _, b60, _ = _clip_windows((path, 8, "offset60"))
    assert len(b60) == len(range(60, len(x) - 240 + 1, 120))


def test_model_file_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a model")
    with pytest.raises(MotionlogError, match="not a motionlog realism model"):
        RealismModel.load(bad)
    with pytest.raises(MotionlogError, match="cannot read"):
        RealismModel.load(tmp_path / "missing.pt")


def test_speed_limit_removes_what_exceeds_it():
    t = np.arange(240) / FS
    slow = 0.2 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.array([1.0, 0.8, 0.6])  # <= 0.63 rad/s
    fast = 0.2 * np.sin(2 * np.pi * 8.0 * t)[:, None] * np.array([1.0, 0.5, 0.7])  # ~10 rad/s
    kept, removed = speed_limit_filter(slow + fast, FS, np.array([3.0, 3.0, 3.0]), n_directions=16)
    assert removed.any()
    inner = slice(20, -20)
    assert np.abs(kept[inner] - slow[inner]).max() < 0.03
    assert np.abs(np.gradient(kept[inner], axis=0) * FS).max() < 3.0
    # a limit above every component's speed keeps everything
    kept_all, removed_none = speed_limit_filter(slow + fast, FS, np.array([50.0] * 3), 16)
    assert not removed_none.any() and np.allclose(kept_all, slow + fast)


def test_memd_stream_is_seamless_and_exact_at_120_hz_input():
    rng = np.random.default_rng(2)
    t_in = np.arange(1000) / 120.0  # 8.3 s at 120 Hz -> 60 Hz grid, several windows
    x = np.stack(
        [
            np.sin(2 * np.pi * f * t_in + p)
            for f, p in zip((0.4, 1.1, 3.0), rng.uniform(0, 6, 3), strict=True)
        ],
        1,
    )
    x += 0.05 * np.sin(2 * np.pi * 7.0 * t_in)[:, None]
    stream = MemdStream(3, n_directions=16, max_imfs=4)
    parts = [stream.push(int(round(ti * 1e9)), xi) for ti, xi in zip(t_in, x, strict=True)]
    parts.append(stream.finish())
    parts = [p for p in parts if p is not None]
    times = np.concatenate([p.time_ns for p in parts])
    imfs = np.concatenate([p.imfs for p in parts])
    grid = x[::2]  # the 60 Hz grid falls on every other 120 Hz sample
    assert len(times) == len(grid) and np.allclose(np.diff(times), 1e9 / 60, atol=1)
    res = np.concatenate([p.residue for p in parts])
    basic = np.concatenate([p.basic for p in parts])
    real = np.concatenate([p.realistic for p in parts])
    assert np.abs(imfs.sum(1) + res - grid).max() < 1e-10
    assert np.abs(basic + real - grid).max() < 1e-10
    # no seams: the basic motion's frame-to-frame step stays that of the input
    assert np.abs(np.diff(basic, axis=0)).max() < 1.5 * np.abs(np.diff(grid, axis=0)).max()
    spec = np.concatenate([p.spectrum for p in parts])
    assert spec.shape == (len(grid), 30)


def test_keyframes_toml_and_errors(tmp_path):
    f = tmp_path / "k.toml"
    f.write_text(
        'interpolation = "linear"\n[[pose]]\ntime = 0\na = 10\n[[pose]]\ntime = 1\na = 20\nb = 5\n'
    )
    kf = load_keyframes(f, ["a", "b"])
    t, y = kf.sample(60.0)
    assert (
        len(t) == 61
        and np.isclose(y[30, 0], np.deg2rad(15.0))
        and np.isclose(y[-1, 1], np.deg2rad(5))
    )
    f.write_text("[[pose]]\ntime = 0\nzz = 1\n[[pose]]\ntime = 1\n")
    with pytest.raises(MotionlogError, match="unknown joint 'zz'"):
        load_keyframes(f, ["a"])
    f.write_text("[[pose]]\ntime = 1\n[[pose]]\ntime = 0\n")
    with pytest.raises(MotionlogError, match="times must increase"):
        load_keyframes(f, ["a"])


def test_train_realism_cli_augments_the_training_clips_only(tmp_path, shared_data):
    import json

    from motionlog.cli import main
    from motionlog.processors.realism_data import load_windows
    from motionlog.processors.realism_model import split_by_clip

    bvh = shared_data / "bvh/bandai/dataset-1"
    files = [str(bvh / f"dataset-1_walk_{s}.bvh")
             for s in ("active_001", "angry_001", "giant_001", "normal_001")]  # fmt: skip
    cache, out = tmp_path / "w.npz", tmp_path / "m.pt"
    common = [
        "train",
        "realism",
        *files,
        "-o",
        str(out),
        "--epochs",
        "1",
        "--directions",
        "8",
        "--test-fraction",
        "0.25",
        "--windows-cache",
        str(cache),
        "--no-progress",
    ]
    with pytest.raises(SystemExit) as done:
        main([*common, "--augment", "mirror"])
    assert done.value.code == 0
    w = load_windows(cache)
    test = split_by_clip(len(w.clips), 0.25, 0)
    n_test = int(test[w.clip].sum())
    assert w.variants == ["", "mirror"] and 0 < n_test < int(w.original.sum())
    assert not test[w.clip[~w.original]].any()  # no test clip augmented
    assert (~w.original).sum() == (w.original & ~test[w.clip]).sum()  # one mirror each
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["windows"]["test"] == n_test
    assert report["windows"]["train"] == len(w.basic) - n_test
    assert report["augment"]["variants"] == ["mirror"] and "--augment mirror" in report["command"]
    with pytest.raises(SystemExit):  # from the cache, without the augmentation it holds
        main(common)
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["windows"]["train"] == int(w.original.sum()) - n_test
