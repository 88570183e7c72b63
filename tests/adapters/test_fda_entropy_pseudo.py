"""FDA, entropy and pseudo-label rules against independent computations and hand-made inputs."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from adapters.entropy import entropy_loss, normalised_entropy
from adapters.fda import fda, window
from adapters.pseudo import IGNORE, class_thresholds, pseudo_labels


def numpy_fda(src: np.ndarray, trg: np.ndarray, L: float) -> np.ndarray:
    """The swap written the other way round: fftshift, then the centred (2b+1)^2 block of frequencies -b..b."""
    h, w = src.shape[-2:]
    b = int(np.floor(min(h, w) * L))
    if b == 0:  # an empty window: nothing to swap
        return src.copy()
    fs = np.fft.fftshift(np.fft.fft2(src), axes=(-2, -1))
    ft = np.fft.fftshift(np.fft.fft2(trg), axes=(-2, -1))
    amp, phase = np.abs(fs), np.angle(fs)
    cy, cx = h // 2, w // 2
    amp[..., cy - b:cy + b + 1, cx - b:cx + b + 1] = np.abs(ft)[..., cy - b:cy + b + 1, cx - b:cx + b + 1]
    return np.real(np.fft.ifft2(np.fft.ifftshift(amp * np.exp(1j * phase), axes=(-2, -1))))


@pytest.fixture
def images():
    rng = np.random.default_rng(0)
    return rng.uniform(0, 1, (2, 3, 128, 112)), rng.uniform(0, 1, (2, 3, 128, 112)) ** 2


def test_fda_matches_an_independent_numpy_swap(images):
    src, trg = images
    for L in (0.01, 0.05, 0.09):
        ours = fda(torch.from_numpy(src), torch.from_numpy(trg), L, clip=False).numpy()
        assert np.allclose(ours, numpy_fda(src, trg, L), atol=1e-9), L


def test_fda_keeps_the_source_phase_and_takes_the_targets_low_frequency_amplitude(images):
    src, trg = images
    L = 0.09
    b = window(128, 112, L)
    out = fda(torch.from_numpy(src), torch.from_numpy(trg), L, clip=False).numpy()
    fo, fs, ft = (np.fft.fft2(x) for x in (out, src, trg))
    low = np.zeros((128, 112), bool)
    low[np.r_[0:b + 1, 128 - b:128][:, None], np.r_[0:b + 1, 112 - b:112][None, :]] = True
    assert np.allclose(np.abs(fo)[..., low], np.abs(ft)[..., low])
    assert np.allclose(np.abs(fo)[..., ~low], np.abs(fs)[..., ~low])
    strong = np.abs(fo) > 1e-6
    dphase = np.angle(fo * np.conj(fs))
    assert np.allclose(dphase[strong], 0.0, atol=1e-6)
    assert not np.allclose(out, src)


def test_fda_with_L_zero_is_the_source_and_a_target_of_another_size_is_resized(images):
    src, trg = (torch.from_numpy(x).float() for x in images)
    assert torch.equal(fda(src, trg, 0.0), src)
    big = torch.rand(2, 3, 256, 224)
    out = fda(src, big, 0.05)
    assert out.shape == src.shape and out.min() >= 0 and out.max() <= 1
    with pytest.raises(ValueError, match="same B and C"):
        fda(src, torch.rand(2, 1, 128, 112), 0.01)
    with pytest.raises(ValueError, match="band L"):
        fda(src, trg, 0.6)


def test_entropy_is_zero_for_one_hot_and_one_for_uniform():
    one_hot = torch.zeros(1, 5, 4, 4)
    one_hot[:, 2] = 1.0
    assert torch.allclose(normalised_entropy(one_hot), torch.zeros(1, 4, 4))
    uniform = torch.full((1, 5, 4, 4), 0.2)
    assert torch.allclose(normalised_entropy(uniform), torch.ones(1, 4, 4))
    # Through the loss: confident logits give ~0, flat logits the maximum (1 + 1e-8) ** ita.
    confident = torch.zeros(1, 5, 4, 4)
    confident[:, 1] = 60.0
    assert float(entropy_loss(confident)) < 1e-12
    assert float(entropy_loss(torch.zeros(1, 5, 4, 4), ita=2.0)) == pytest.approx(1.0, abs=1e-6)


def test_pseudo_label_thresholds_follow_the_percentile_rule_and_the_cap():
    # Class 1 is predicted at confidences 0.55 .. 0.85, class 2 at 0.92 .. 0.99 (above the cap).
    conf1 = np.linspace(0.55, 0.85, 10)
    conf2 = np.linspace(0.92, 0.99, 6)
    probs = np.zeros((1, 3, 1, 16))
    for i, c in enumerate(conf1):
        probs[0, 1, 0, i], probs[0, 0, 0, i] = c, 1 - c
    for i, c in enumerate(conf2):
        probs[0, 2, 0, 10 + i], probs[0, 0, 0, 10 + i] = c, 1 - c
    labels, thresholds = pseudo_labels(probs, percentile=66.0, cap=0.9)
    assert thresholds[1] == pytest.approx(np.percentile(conf1, 66))
    assert thresholds[2] == pytest.approx(0.9)  # the 66th percentile (0.966) is capped
    assert thresholds[0] == pytest.approx(0.9)  # nobody predicts background: the cap
    kept1 = conf1 >= np.percentile(conf1, 66)
    assert (labels[0, 0, :10] == np.where(kept1, 1, IGNORE)).all()
    assert (labels[0, 0, 10:] == 2).all()  # all of class 2 clears the capped threshold
    with pytest.raises(ValueError, match="shape"):
        class_thresholds(np.zeros(3), np.zeros(4, int), 2)
