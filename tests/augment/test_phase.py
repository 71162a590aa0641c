"""Phase alignment (augment/phase.py): events at one phase of the cycle in every clip, the
periodic / not periodic decision, stitching cycles back together, and the generator's cycle
mode (trains, samples near two clips at their training lengths, saves and loads)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motionlog.augment.phase import PhaseSignal, cycles, is_periodic, relative_xz, stitch
from motionlog.augment.train import MotionGenerator
from motionlog.schemas.errors import MotionlogError
from tests.augment.clips import gait_clip

torch.set_num_threads(1)


def sines(phases, frames=200, period=25.0, dim=4, seed=0):
    """Clips whose features are one sine (same period, shared per-feature weights), each clip
    at its own phase, plus noise; returns the clips and the phase angle per frame."""
    rng = np.random.default_rng(seed)
    weights = rng.normal(size=dim)
    t = np.arange(frames)
    out, angles = [], []
    for ph in phases:
        w = 2 * np.pi * t / period + ph
        out.append(np.sin(w)[:, None] * weights + rng.normal(0, 0.05, (frames, dim)))
        angles.append(w)
    return out, angles


def test_events_fall_on_one_phase_in_every_clip():
    feats, angles = sines([0.0, 1.0, 2.5, 4.0, 5.5])
    ps = PhaseSignal().fit(feats)
    at = []
    for f, w in zip(feats, angles, strict=True):
        ev = ps.events(f)
        assert 6 <= len(ev) <= 8  # 200 frames of a 25-frame period: 8 maxima, edges may drop
        gaps = np.diff(ev)
        assert np.all(np.abs(gaps - 25) <= 2)
        at.append(np.angle(np.exp(1j * w[ev])))
    at = np.concatenate(at)
    # one phase for all clips (the direction's sign is shared): circular spread small
    centre = np.angle(np.mean(np.exp(1j * at)))
    assert np.max(np.abs(np.angle(np.exp(1j * (at - centre))))) < 0.5  # rad
    assert ps.period(feats[0]) == pytest.approx(25, abs=2)


def test_periodic_only_when_clips_hold_several_cycles():
    feats, _ = sines([0.0, 2.0, 4.0])
    assert is_periodic(PhaseSignal().fit(feats), feats)
    bumps = [
        np.sin(np.pi * np.linspace(0, 1, 60))[:, None] ** 2 * [1.0, -0.5] + 0.01 * k
        for k in range(3)
    ]  # one raise and lower per clip
    assert not is_periodic(PhaseSignal().fit(bumps), bumps)
    assert cycles(np.array([3, 10, 18])) == [(3, 10), (10, 18)]
    assert cycles(np.array([4])) == []


def test_stitch_keeps_lengths_seams_and_continues_the_root():
    rng = np.random.default_rng(1)
    xz = [2, 3]
    parts = []
    for n in (10, 12, 9):
        p = rng.normal(size=(n, 4))
        p[:, xz] = np.linspace(0, 1, n)[:, None] * [1.0, 2.0]  # each cycle from its own start
        parts.append(p)
    out = stitch(parts, xz)
    assert out.shape == (10 + 12 + 9 - 2, 4)
    assert np.array_equal(out[:10], parts[0])
    # the root continues: each cycle adds its own travel, 3 cycles of (1, 2)
    assert np.allclose(out[-1, xz], [3.0, 6.0])
    assert np.all(np.diff(out[:, 2]) >= 0)
    # no jump at a seam beyond the part's own step, and the fade is gone at the part's end
    seam = 9 + 11
    assert np.allclose(out[seam, [0, 1]], parts[1][-1, [0, 1]])
    with pytest.raises(MotionlogError, match="no cycles"):
        stitch([])
    rel = relative_xz(parts[1] + 5.0, xz)
    assert np.allclose(rel[0, xz], 0) and np.allclose(rel[:, :2], parts[1][:, :2] + 5.0)


def test_generator_learns_cycles_of_periodic_clips(tmp_path):
    clips = [gait_clip(k, frames=140 + 10 * k, period=30.0) for k in range(5)]
    gen = MotionGenerator(adversarial=True, epochs=4, frames=12, batch_size=4, seed=0)
    gen.fit(clips)
    assert gen.cycles_
    assert np.all(np.abs(gen.unit_lengths_ - 31) <= 3)  # end inclusive: period + 1 frames
    assert len(gen.unit_clip_) == len(gen.latents_[0]) >= 3 * len(clips)
    assert len(gen.losses_["recon"]) == 4 and np.isfinite(gen.losses_["loss"]).all()
    near = gen.sample(4, 0, near_sampling=True)
    for g in near:  # a chain of cycles cut to the mean length of its two sources
        lengths = [c.frames for c in clips if c.source in g.sources]
        assert len(g.sources) == 2 and len(g.features) == round(np.mean(lengths))
        assert np.isfinite(g.features).all() and g.features.shape[1] == gen.format_.dim
    prior = gen.sample(3, 1, near_sampling=False)
    assert all(g.sources == [] and len(g.features) in [c.frames for c in clips] for g in prior)
    back = MotionGenerator.load(gen.save(tmp_path / "m.pt"))
    assert back.cycles_ and np.array_equal(back.unit_clip_, gen.unit_clip_)
    for a, b in zip(near, back.sample(4, 0, near_sampling=True), strict=True):
        assert np.allclose(a.features, b.features, atol=1e-5)
    # a pool of given clips (augment vae INPUT --model): its own cycles are encoded
    back.use_pool(clips[:2])
    assert set(back.unit_clip_) == {0, 1}
    assert all(set(g.sources) <= {clips[0].source, clips[1].source}
               for g in back.sample(3, 2))  # fmt: skip


def test_generator_keeps_whole_clips_when_not_periodic_or_off():
    raises = [gait_clip(k, frames=50 + 5 * k, period=0) for k in range(4)]
    gen = MotionGenerator(adversarial=False, epochs=2, frames=12, batch_size=4).fit(raises)
    assert not gen.cycles_ and np.array_equal(gen.unit_clip_, np.arange(4))
    walks = [gait_clip(k, frames=140, period=30.0) for k in range(3)]
    off = MotionGenerator(adversarial=False, epochs=2, frames=12, phase="off").fit(walks)
    assert not off.cycles_ and len(off.latents_[0]) == 3
    with pytest.raises(MotionlogError, match="phase must be auto or off"):
        MotionGenerator(phase="sometimes", epochs=1).fit(walks)
