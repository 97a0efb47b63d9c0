"""Training: both losses fall, the run is deterministic, and --resume continues exactly."""

import csv

import torch

from sadp_train.fit import TrainConfig, fit
from sadp_train.model import ModelConfig


def _cfg(**kw):
    base = dict(epochs=30, seed=7, batch_size=32, lr=3e-3, lambda_max=0.1, checkpoint_every=1000)
    base.update(kw)
    return TrainConfig(**base)


def _mean(rows, key):
    return sum(r[key] for r in rows) / len(rows)


def test_short_run_lowers_both_losses_and_writes_curves(small_set, tmp_path):
    # lambda_max 1: the tiny head learns within 300 steps (the paper default 0.1 needs longer).
    # Two noise draws keep it short on a loaded CI core; the resume test below uses the default 8.
    res = fit(small_set, tmp_path / "run", _cfg(lambda_max=1.0, noise_draws=2), ModelConfig.tiny(), progress="none", export=False, threads=1)
    h = res.history
    assert res.finished and len(h) == res.steps and res.steps > 100
    first, last = h[:15], h[-15:]
    assert _mean(last, "loss_action") < 0.8 * _mean(first, "loss_action")
    assert _mean(last, "loss_cont") < 0.8 * _mean(first, "loss_cont")
    assert h[0]["lambda"] == 0.0 and abs(h[-1]["lambda"] - 1.0) < 1e-9
    assert (tmp_path / "run" / "loss_curves.png").stat().st_size > 1000
    with open(tmp_path / "run" / "loss_curves.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == res.steps and {"loss_action", "loss_cont", "lambda", "lr"} <= set(rows[0])


def test_deterministic_and_resume_continues_at_the_same_step(small_set, tmp_path):
    cfg = dict(epochs=2, checkpoint_every=5)
    assert _cfg(**cfg).noise_draws == 8  # several draws per encoded observation, resumed exactly
    a = fit(small_set, tmp_path / "a", _cfg(**cfg), ModelConfig.tiny(), progress="none", export=False, threads=1)
    # Interrupted after step 7 (mid-epoch), then resumed.
    b1 = fit(small_set, tmp_path / "b", _cfg(**cfg, max_steps=7), ModelConfig.tiny(), progress="none", export=False, threads=1)
    assert not b1.finished and b1.steps == 7
    b2 = fit(small_set, tmp_path / "b", _cfg(**cfg), None, resume=True, progress="none", export=False, threads=1)
    assert b2.finished and b2.steps == a.steps
    assert [r["step"] for r in b2.history] == list(range(1, a.steps + 1))
    assert [r["loss_action"] for r in b2.history] == [r["loss_action"] for r in a.history]
    sa = torch.load(tmp_path / "a" / "checkpoint.pt", weights_only=False)
    sb = torch.load(tmp_path / "b" / "checkpoint.pt", weights_only=False)
    for k, v in sa["ema"]["model"].items():
        assert torch.equal(v, sb["ema"]["model"][k]), k


def test_resume_refuses_a_different_variant(small_set, tmp_path):
    import pytest

    from sadp_train.errors import SadpTrainError

    fit(small_set, tmp_path / "r", _cfg(epochs=1, max_steps=2), ModelConfig.tiny(), progress="none", export=False, threads=1)
    with pytest.raises(SadpTrainError, match="variant"):
        fit(small_set, tmp_path / "r", _cfg(epochs=1, variant="task_only"), None, resume=True, progress="none", export=False, threads=1)


def test_loss_curves_of_a_variant_without_a_head_plot_without_warnings(tmp_path):
    import warnings

    from sadp_train.fit import write_curves

    history = [{"step": i, "epoch": 0, "loss_action": 1.0 / i, "loss_cont": 0.0, "lambda": 0.0} for i in range(1, 120)]
    gates = [{"step": 100, "pos_err_mm_median": 3.0, "pos_err_mm_p90": 9.0}]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_curves(history, tmp_path, gates)
    assert (tmp_path / "loss_curves.png").stat().st_size > 1000
    assert (tmp_path / "loss_curves.csv").read_text().splitlines()[0] == "step,epoch,loss_action,loss_cont,lambda"
