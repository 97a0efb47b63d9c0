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


def test_a_warm_start_records_the_whole_chain_of_training_time(trained, small_set, tmp_path):
    # The first run's bundle: one run, complete, its seconds the optimiser steps + gates + head stage.
    first = json.loads((trained.bundle / "policy.json").read_text())["provenance"]["training_chain"]
    assert first["runs"] == 1 and first["complete"] is True
    assert first["seconds"] == pytest.approx(first["this_run_seconds"]) and first["seconds"] > 0
    # A warm start from that bundle adds its own time to the first run's.
    cfg = TrainConfig(epochs=1, batch_size=64, lr=1e-3, init=str(trained.bundle), checkpoint_every=1000, head_epochs=0)
    res = fit(small_set, tmp_path / "second", cfg, None, progress="none", threads=1)
    second = json.loads((res.bundle / "policy.json").read_text())["provenance"]["training_chain"]
    assert second["runs"] == 2 and second["complete"] is True
    assert second["seconds"] == pytest.approx(first["seconds"] + second["this_run_seconds"])
    # A bundle warm-started from a run whose time was never recorded says its chain is incomplete.
    old = tmp_path / "old"
    old.mkdir()
    for name in ("weights.safetensors", "policy.json"):
        (old / name).write_bytes((trained.bundle / name).read_bytes())
    pj = json.loads((old / "policy.json").read_text())
    del pj["provenance"]["training_chain"]
    pj["provenance"]["init"] = "/somewhere/earlier/init"
    (old / "policy.json").write_text(json.dumps(pj))
    from sadp_train.fit import init_chain

    # Its time is what the bundle kept: the last gate's training seconds and evaluation, the head stage.
    prov = pj["provenance"]
    kept = prov["gate"]["train_seconds"] + prov["gate"]["seconds"] + prov["head_stage"]["seconds"]
    assert init_chain(old) == {"seconds": pytest.approx(kept), "runs": 1, "complete": False}
