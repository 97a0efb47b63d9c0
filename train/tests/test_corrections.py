"""Training on corrections (corrections.py): operator frames of a taken-over rollout weighted up,
the policy frames that led to the takeover weighted 0, everything else 1; the weighted denoiser
loss; a set without the `source` tensor trains as before."""

import numpy as np
import pytest
import torch

from sadp_train.corrections import POLICY, SCRIPT, TELEOP, correction_weights
from sadp_train.fit import weighted_mse


def tensors(*episodes):
    episode = np.concatenate([np.full(len(s), i) for i, s in enumerate(episodes)])
    return {"episode": episode, "source": np.concatenate([np.asarray(s, dtype=np.uint8) for s in episodes])}


def test_a_takeover_weights_the_operator_up_and_the_frames_before_it_zero():
    rollout = [POLICY] * 12 + [TELEOP] * 5 + [POLICY] * 3   # taken over after frame 11, handed back after 16
    demo = [SCRIPT] * 6
    w, report = correction_weights(tensors(rollout, demo), correction_weight=2.0, pre_intervention=4)
    assert w[:8].tolist() == [1.0] * 8                 # the policy frames the operator let run
    assert w[8:12].tolist() == [0.0] * 4               # the 4 before the takeover
    assert w[12:17].tolist() == [2.0] * 5              # the operator's correction
    assert w[17:20].tolist() == [1.0] * 3              # the policy again after the hand-back
    assert w[20:].tolist() == [1.0] * 6                # a scripted demonstration
    assert report["corrected_episodes"] == 1 and report["takeovers"] == 1
    assert report["operator_frames"] == 5 and report["frames_weighted_zero"] == 4


def test_a_teleop_demonstration_is_not_a_correction_and_an_early_takeover_is_clipped():
    w, report = correction_weights(tensors([TELEOP] * 5, [POLICY] * 2 + [TELEOP] * 3), pre_intervention=8)
    assert w[:5].tolist() == [1.0] * 5
    assert w[5:7].tolist() == [0.0, 0.0] and w[7:].tolist() == [2.0] * 3
    assert report["corrected_episodes"] == 1


def test_without_a_source_tensor_every_frame_weighs_one():
    w, report = correction_weights({"episode": np.zeros(7, dtype=np.int64)})
    assert w.tolist() == [1.0] * 7 and "before 2026-12-22" in report["rule"]


def test_bad_options_are_refused():
    with pytest.raises(ValueError, match="--correction-weight"):
        correction_weights(tensors([POLICY]), correction_weight=-1)
    with pytest.raises(ValueError, match="--pre-intervention"):
        correction_weights(tensors([POLICY]), pre_intervention=-2)


def test_the_weighted_loss_is_the_plain_mean_for_equal_weights_and_ignores_zero_weights():
    g = torch.Generator().manual_seed(0)
    pred, target = torch.randn(6, 4, 7, generator=g), torch.randn(6, 4, 7, generator=g)   # 3 frames x 2 draws
    equal = weighted_mse(pred, target, torch.ones(3), k_draws=2)
    torch.testing.assert_close(equal, torch.nn.functional.mse_loss(pred, target))
    only_first = weighted_mse(pred, target, torch.tensor([1.0, 0.0, 0.0]), k_draws=2)
    torch.testing.assert_close(only_first, torch.nn.functional.mse_loss(pred[:2], target[:2]))


def test_a_training_set_with_corrections_weights_its_frames_and_trains(tmp_path):
    from sadp_train.dataset import TrainingSet
    from sadp_train.fit import TrainConfig, fit
    from sadp_train.model import ModelConfig
    from sadp_train.synthetic import write_synthetic

    folder = write_synthetic(tmp_path / "set", episodes=6, points=32, seed=3, corrected=2)
    data = TrainingSet(folder, holdout=1, correction_weight=3.0, pre_intervention=2)
    report = data.data_report["corrections"]
    assert report["corrected_episodes"] == 2 and report["takeovers"] == 2
    assert report["frames_weighted_zero"] == 4
    w = data.weight.numpy()
    assert set(np.unique(w).tolist()) == {0.0, 1.0, 3.0}
    assert data.batch(torch.arange(3))["weight"].shape == (3,)
    # A fit records the weighting in its provenance and keeps it on resume.
    cfg = TrainConfig(epochs=1, batch_size=16, lr=1e-3, checkpoint_every=1000, correction_weight=3.0, pre_intervention=2, head_epochs=0)
    res = fit(folder, tmp_path / "run", cfg, ModelConfig.tiny(), progress="none", threads=1)
    import json

    prov = json.loads((res.bundle / "policy.json").read_text())["provenance"]
    assert prov["data_report"]["corrections"]["correction_weight"] == 3.0
    with pytest.raises(Exception, match="correction_weight"):
        fit(folder, tmp_path / "run", TrainConfig(epochs=2, batch_size=16, lr=1e-3, correction_weight=1.0), None, resume=True, progress="none", threads=1)
