"""The head-only stage: only the continuation head changes, its focal loss falls, and the record
reaches the checkpoint (and from there the bundle's provenance)."""

import pytest
import torch

from sadp_train.errors import SadpTrainError
from sadp_train.fit import TrainConfig, fit
from sadp_train.fit_head import fit_head
from sadp_train.model import ModelConfig


def _short_run(small_set, out, variant="sadp"):
    cfg = TrainConfig(epochs=1, seed=3, batch_size=32, lr=3e-3, lambda_max=0.1, checkpoint_every=1000, variant=variant)
    fit(small_set, out, cfg, ModelConfig.tiny(), progress="none", export=False, threads=1)
    return out / "checkpoint.pt"


def test_only_the_head_changes_and_its_loss_falls(small_set, tmp_path):
    ckpt = _short_run(small_set, tmp_path / "run")
    rec = fit_head(ckpt, tmp_path / "head.pt", epochs=200, lr=5e-2, threads=1, progress=False)
    assert rec["loss_after"] < rec["loss_before"]
    assert rec["p_boundary_mean"] < rec["p_continue_mean"], rec
    a = torch.load(ckpt, weights_only=False)
    b = torch.load(tmp_path / "head.pt", weights_only=False)
    assert b["head_stage"] == rec
    for part in ("model", "ema"):
        wa = a["ema"]["model"] if part == "ema" else a["model"]
        wb = b["ema"]["model"] if part == "ema" else b["model"]
        for k, v in wa.items():
            if k.startswith("encoder.head."):
                assert not torch.equal(v, wb[k]), f"{part}: {k} did not change"
            else:
                assert torch.equal(v, wb[k]), f"{part}: {k} changed"


def test_refuses_a_variant_without_a_head(small_set, tmp_path):
    ckpt = _short_run(small_set, tmp_path / "run", variant="task_only")
    with pytest.raises(SadpTrainError, match="task_only has no continuation head"):
        fit_head(ckpt, tmp_path / "head.pt", epochs=5, progress=False)


def test_fit_ends_with_the_head_stage_and_the_bundle_is_gated_after_it(small_set, tmp_path):
    import json

    cfg = TrainConfig(epochs=1, seed=3, batch_size=32, lr=3e-3, checkpoint_every=1000, head_epochs=150, holdout=2)
    res = fit(small_set, tmp_path / "run", cfg, ModelConfig.tiny(), progress="none", export=True, threads=1)
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    stage = state["head_stage"]
    assert stage["epochs"] == 150 and stage["loss_after"] < stage["loss_before"], stage
    # The fit's last gate and the gate of the head it ships, on the same step and frames.
    before, after = state["gates"][-2], state["gates"][-1]
    assert before.get("after") is None and after["after"] == "head_stage" and before["step"] == after["step"]
    assert before["frames"] == after["frames"] > 0
    prov = json.loads((res.bundle / "policy.json").read_text())["provenance"]
    assert prov["head_stage"] == stage
    assert prov["gate"]["after"] == "head_stage" and prov["gate_fit"].get("after") is None

    # The same stage on the shipped bundle (weights.safetensors) and its training set.
    from safetensors.numpy import load_file

    from sadp_train.fit_head import fit_head_bundle

    rec = fit_head_bundle(res.bundle, small_set, tmp_path / "again", epochs=100, lr=5e-2, progress=False)
    again = json.loads((tmp_path / "again" / "policy.json").read_text())["provenance"]
    assert again["head_stage"]["epochs"] == 100 and again["head_stage"]["loss_after"] == rec["loss_after"]
    assert again["gate"]["after"] == "head_stage" and again["gate_fit"] == prov["gate"]
    assert again["epochs"] == prov["epochs"] and again["dataset"] == prov["dataset"]  # the fit's provenance is kept
    wa, wb = load_file(str(res.bundle / "weights.safetensors")), load_file(str(tmp_path / "again" / "weights.safetensors"))
    assert set(wa) == set(wb)
    for k in wa:
        assert (k.startswith("encoder.head.")) != bool((wa[k] == wb[k]).all()), k


def test_the_bundle_stage_refuses_another_training_set(small_set, tmp_path):
    from sadp_train.fit_head import fit_head_bundle
    from sadp_train.synthetic import write_synthetic

    cfg = TrainConfig(epochs=1, seed=3, batch_size=32, lr=3e-3, checkpoint_every=1000, head_epochs=0)
    res = fit(small_set, tmp_path / "run", cfg, ModelConfig.tiny(), progress="none", export=True, threads=1)
    other = write_synthetic(tmp_path / "other", episodes=12, points=64, seed=9)
    with pytest.raises(SadpTrainError, match="normaliser .* differs"):
        fit_head_bundle(res.bundle, other, tmp_path / "again", epochs=5, progress=False)
    with pytest.raises(SadpTrainError, match="another folder"):
        fit_head_bundle(res.bundle, small_set, res.bundle, epochs=5, progress=False)


def test_head_epochs_zero_skips_the_stage(small_set, tmp_path):
    cfg = TrainConfig(epochs=1, seed=3, batch_size=32, lr=3e-3, checkpoint_every=1000, head_epochs=0)
    fit(small_set, tmp_path / "run", cfg, ModelConfig.tiny(), progress="none", export=False, threads=1)
    state = torch.load(tmp_path / "run" / "checkpoint.pt", weights_only=False)
    assert "head_stage" not in state and all(g.get("after") is None for g in state["gates"])
