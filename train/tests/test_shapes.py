"""Network shapes for every variant."""

import pytest
import torch

from sadp_train.export import encoder_io
from sadp_train.model import VARIANTS, ModelConfig, SADPPolicy


def _batch(b, cfg):
    return {
        "points": torch.rand(b, 2, cfg.n_points, 3) * 2 - 1,
        "proprio": torch.rand(b, 2, 20),
        "task_emb": torch.randn(b, 384),
        "subgoal_emb": torch.randn(b, 384),
        "subgoal_pos": torch.tensor([0, 3, 1][:b]),
    }


@pytest.mark.parametrize("variant", VARIANTS)
def test_forward_shapes(variant):
    cfg = ModelConfig.tiny(variant=variant, n_points=64)
    m = SADPPolicy(cfg)
    b = _batch(3, cfg)
    eps, logit = m(b, torch.randn(3, 4, 8), torch.tensor([0, 50, 99]))
    assert eps.shape == (3, 4, 8)
    assert (logit is not None) == cfg.has_head
    if logit is not None:
        assert logit.shape == (3,)
    cond, _ = m.encoder(b["points"], b["proprio"], b["task_emb"], b["subgoal_emb"] if cfg.subgoal_input == "text" else b["subgoal_pos"])
    assert cond.shape == (3, cfg.cond_dim)
    names, outs = encoder_io(cfg)
    assert ("continuation" in outs) == cfg.has_head


def test_variant_inputs_and_dims():
    full = ModelConfig(variant="sadp")
    assert full.cond_dim == 2 * (64 + 64) + 128 + 128
    assert ModelConfig(variant="task_only").cond_dim == 2 * 128 + 128
    assert ModelConfig(variant="no_sg_action").cond_dim == 2 * 128 + 128
    assert encoder_io(ModelConfig(variant="task_only"))[0] == ["points", "proprio", "task_emb"]
    assert encoder_io(ModelConfig(variant="sg_index"))[0][-1] == "subgoal_pos"
    assert not ModelConfig(variant="sg_action_only").has_head


def test_subgoal_changes_the_condition_only_where_it_should():
    torch.manual_seed(0)
    b = _batch(2, ModelConfig.tiny(n_points=64))
    other = torch.randn(2, 384)
    for variant, cond_moves in (("sadp", True), ("no_sg_action", False)):
        enc = SADPPolicy(ModelConfig.tiny(variant=variant, n_points=64)).encoder
        c1, p1 = enc(b["points"], b["proprio"], b["task_emb"], b["subgoal_emb"])
        c2, p2 = enc(b["points"], b["proprio"], b["task_emb"], other)
        assert (not torch.allclose(c1, c2)) == cond_moves
        assert not torch.allclose(p1, p2)  # the head sees the subgoal in both


def test_unet_levels_fit_horizon_4():
    for dims in ((16, 32, 64), (16, 32)):
        m = SADPPolicy(ModelConfig.tiny(n_points=64, down_dims=dims))
        out = m.denoiser(torch.randn(1, 4, 8), torch.tensor([10]), torch.randn(1, m.cfg.cond_dim))
        assert out.shape == (1, 4, 8)


def test_bad_variant():
    with pytest.raises(ValueError, match="variant 'nope'"):
        ModelConfig(variant="nope")
