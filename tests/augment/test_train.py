"""Real tiny torch training: a few VAE epochs lower the loss (with and without the
discriminators); sampling near samples; the GAN trains; a saved model samples the same."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from motionlog.augment.train import MotionGenerator, plot_losses
from motionlog.schemas.errors import MotionlogError
from tests.augment.clips import wave_clip

torch.set_num_threads(1)
CLIPS = [wave_clip(k, frames=40 + 5 * k) for k in range(6)]


@pytest.mark.parametrize("adversarial", [False, True])
def test_few_epoch_vae_training_lowers_the_loss(adversarial, tmp_path):
    gen = MotionGenerator(adversarial=adversarial, epochs=15, frames=12, batch_size=3, lr=3e-3)
    gen.fit(CLIPS)
    recon = gen.losses_["recon"]
    assert len(recon) == 15
    assert np.mean(recon[-3:]) < 0.8 * np.mean(recon[:3])
    assert gen.losses_["loss"][-1] < gen.losses_["loss"][0]
    if adversarial:  # the discriminators start after the warm-up (half the epochs)
        adv = np.array(gen.losses_["adv_g"])
        assert len(adv) == 15 and np.isnan(adv[:7]).all() and np.isfinite(adv[7:]).all()
    png = plot_losses(gen.losses_, tmp_path / "losses.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sampling_near_samples_uses_training_posteriors(tmp_path):
    gen = MotionGenerator(adversarial=False, epochs=3, frames=16, batch_size=6).fit(CLIPS)
    near = gen.sample(5, 0, near_sampling=True)
    prior = gen.sample(5, 0, near_sampling=False)
    assert all(len(g.sources) == 2 for g in near)
    assert all(g.sources == [] for g in prior)
    names = {c.source for c in CLIPS}
    for g in near:  # its length is the mean of its two sources'
        lengths = [c.frames for c in CLIPS if c.source in g.sources]
        assert set(g.sources) <= names
        assert len(g.features) == round(np.mean(lengths))
        assert g.features.shape[1] == gen.format_.dim
    path = gen.save(tmp_path / "m.pt")
    back = MotionGenerator.load(path)
    again = back.sample(5, 0, near_sampling=True)
    for a, b in zip(near, again, strict=True):
        assert np.allclose(a.features, b.features, atol=1e-5)
    assert back.meta_["licence"] == "as the training files"


def test_gan_baseline_trains_and_samples():
    gan = MotionGenerator(kind="gan", epochs=3, frames=16, batch_size=6).fit(CLIPS)
    assert {"adv_g", "dis"} <= set(gan.losses_)
    out = gan.sample(4, 1)
    assert all(np.isfinite(g.features).all() and g.sources == [] for g in out)


def test_bad_model_inputs_are_one_line_errors(tmp_path):
    with pytest.raises(MotionlogError, match="at least 2 clips"):
        MotionGenerator(epochs=1).fit(CLIPS[:1])
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a model")
    with pytest.raises(MotionlogError, match="not an augment model"):
        MotionGenerator.load(junk)
