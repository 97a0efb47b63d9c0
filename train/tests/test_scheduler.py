"""The DDIM step against diffusers' DDIMScheduler (the reference the Rust runtime follows)."""

import pytest
import torch

from sadp_train.scheduler import DDIM


def test_timesteps_and_schedule_shape():
    d = DDIM()
    assert d.timesteps == [90, 80, 70, 60, 50, 40, 30, 20, 10, 0]
    acp = d.alphas_cumprod
    assert acp.shape == (100,) and torch.all(acp[1:] < acp[:-1]) and 0 < acp[-1] < acp[0] < 1


def test_step_matches_diffusers():
    diffusers = pytest.importorskip("diffusers")
    ref = diffusers.DDIMScheduler(num_train_timesteps=100, beta_schedule="squaredcos_cap_v2", clip_sample=True,
                                  set_alpha_to_one=True, steps_offset=0, prediction_type="epsilon")
    ref.set_timesteps(10)
    ours = DDIM()
    assert ref.timesteps.tolist() == ours.timesteps
    torch.testing.assert_close(ref.alphas_cumprod, ours.alphas_cumprod, rtol=0, atol=0)
    g = torch.Generator().manual_seed(0)
    x_ref = x_ours = torch.randn(3, 4, 8, generator=g)
    for t in ours.timesteps:
        eps = torch.randn(3, 4, 8, generator=g) * 1.5  # large enough that clip_sample acts
        x_ref = ref.step(eps, t, x_ref).prev_sample
        x_ours = ours.step(eps, t, x_ours)
        torch.testing.assert_close(x_ours, x_ref, rtol=1e-6, atol=1e-6)
    # Training noise agrees too.
    x0, n, t = torch.randn(5, 4, 8), torch.randn(5, 4, 8), torch.tensor([0, 10, 50, 90, 99])
    torch.testing.assert_close(ours.add_noise(x0, n, t), ref.add_noise(x0, n, t))
