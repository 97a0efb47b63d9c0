"""--init: a warm start from a checkpoint or a bundle's weights.safetensors; a shape mismatch is
one line naming the tensor."""

import json

import pytest
import torch
from safetensors.torch import load_file

from sadp_train.errors import SadpTrainError
from sadp_train.fit import TrainConfig, apply_init, fit, load_init_weights
from sadp_train.model import ModelConfig, SADPPolicy


@pytest.fixture(scope="module")
def trained(small_set, tmp_path_factory):
    out = tmp_path_factory.mktemp("warm")
    res = fit(small_set, out / "run", TrainConfig(epochs=1, batch_size=64, lr=1e-3, checkpoint_every=1000), ModelConfig.tiny(),
              progress="none", threads=1)
    return res


def test_bundle_weights_are_the_ema_in_float16(trained):
    bundle = trained.bundle
    pj = json.loads((bundle / "policy.json").read_text())
    w = load_file(str(bundle / "weights.safetensors"))
    ema = torch.load(trained.out / "checkpoint.pt", weights_only=False)["ema"]["model"]
    assert set(w) == set(ema)
    for k, v in ema.items():
        assert w[k].dtype == torch.float16
        torch.testing.assert_close(w[k].float(), v, atol=1e-3, rtol=1e-3)
    assert pj["network"]["bytes"]["weights.safetensors"] == (bundle / "weights.safetensors").stat().st_size
    assert pj["provenance"]["gate"]["step"] == trained.steps and pj["provenance"]["data_report"]["frames"] > 0


def test_init_from_a_bundle_and_from_a_checkpoint(trained, small_set, tmp_path):
    for source in (trained.bundle, trained.out / "checkpoint.pt"):
        cfg = TrainConfig(epochs=1, batch_size=64, lr=1e-3, max_steps=1, init=str(source), checkpoint_every=1000)
        # No --tiny here: the warm start's widths win.
        res = fit(small_set, tmp_path / source.name, cfg, None, progress="none", export=False, threads=1)
        state = torch.load(res.out / "checkpoint.pt", weights_only=False)
        assert state["model_cfg"]["down_dims"] == list(ModelConfig.tiny().down_dims)
        assert state["step"] == 1 and state["opt"]["state"]  # a fresh optimiser took one step
    weights, net = load_init_weights(trained.bundle)
    model = SADPPolicy(ModelConfig(**{**net, "action_dim": 7}))
    apply_init(model, weights, trained.bundle)
    assert torch.equal(model.state_dict()["encoder.head.weight"], weights["encoder.head.weight"])


def test_init_refuses_a_shape_mismatch_naming_the_tensor(trained, small_set, tmp_path):
    # The bundle predicts relative actions (7 dims); an absolute run (8 dims) cannot use it.
    cfg = TrainConfig(epochs=1, batch_size=64, actions="absolute", init=str(trained.bundle), max_steps=1)
    with pytest.raises(SadpTrainError, match=r"--init .*: tensor `denoiser\.[\w.]+` has shape \[\d+(, \d+)*\], this network needs"):
        fit(small_set, tmp_path / "bad", cfg, None, progress="none", export=False, threads=1)
    with pytest.raises(SadpTrainError, match="not found"):
        fit(small_set, tmp_path / "bad2", TrainConfig(init=str(tmp_path / "nope.pt")), None, progress="none", export=False, threads=1)
