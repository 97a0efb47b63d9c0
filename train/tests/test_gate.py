"""The open-loop gate's numbers on a hand-made case, and the gate in a short run."""

import json

import numpy as np
import pytest

from sadp_train.gate import best_tau, continuation_scores, gate_metrics


def test_gate_numbers_by_hand():
    demo = np.zeros((10, 8))
    demo[:, 6] = 1.0  # identity quaternion
    demo[:5, 7] = 1.0  # gripper open on the first five
    first = demo.copy()
    first[:, 0] = np.arange(10) * 0.01  # errors 0, 10, ..., 90 mm
    first[:, 7] = [0.9, 0.6, 0.4, 1, 1, 0, 0, 0.7, 0, 0]  # frames 2 and 7 disagree
    p = np.array([0.1, 0.9, 0.9, 0.3, 0.9, 0.15, 0.9, 0.9, 0.9, 0.05])
    label = np.array([0, 1, 1, 0, 1, 1, 1, 1, 1, 0])
    row = gate_metrics(first, demo, p, label, tau=0.2)
    assert row["pos_err_mm_median"] == pytest.approx(45.0)
    assert row["pos_err_mm_p90"] == pytest.approx(81.0)
    assert row["over_30mm"] == pytest.approx(0.6)  # 40 … 90 mm
    assert row["gripper_agreement"] == pytest.approx(0.8)
    # tau 0.2: switch predicted on frames 0, 5, 9; true switches 0, 3, 9 -> TP 2, FP 1, FN 1.
    assert row["recall_switch"] == pytest.approx(2 / 3) and row["precision_switch"] == pytest.approx(2 / 3)
    assert row["f1_switch"] == pytest.approx(2 / 3)
    assert row["bacc"] == pytest.approx((2 / 3 + 6 / 7) / 2)
    # Any tau in (0.3, 0.9) also catches frame 3: TP 3, FP 1, FN 0 -> F1 = 2 * 0.75 * 1 / 1.75, the best.
    tau, s = best_tau(p, label)
    assert 0.3 < tau < 0.9 and s["f1_switch"] == pytest.approx(2 * 0.75 * 1.0 / 1.75)
    assert row["best_f1_switch"] == pytest.approx(s["f1_switch"])


def test_no_switch_predicted_is_f1_zero_and_missing_classes_are_null():
    s = continuation_scores(np.full(4, 0.9), np.array([0, 1, 1, 1]), 0.2)
    assert s["f1_switch"] == 0.0 and s["bacc"] == pytest.approx(0.5)
    demo = np.tile([0, 0, 0, 0, 0, 0, 1.0, 1.0], (3, 1))
    row = gate_metrics(demo, demo, np.full(3, 0.9), np.ones(3), 0.2)  # no boundary held out
    assert row["recall_switch"] is None and row["pos_err_mm_median"] == 0.0
    json.dumps(row, allow_nan=False)
    from sadp_train.gate import format_row

    assert "F1 0.00" in format_row(row)


def test_gate_runs_in_a_short_fit(small_set, tmp_path):
    from sadp_train.fit import TrainConfig, fit
    from sadp_train.model import ModelConfig

    cfg = TrainConfig(epochs=1, batch_size=64, lr=1e-3, checkpoint_every=2, holdout=2, noise_draws=2)
    res = fit(small_set, tmp_path / "run", cfg, ModelConfig.tiny(), progress="none", export=False, threads=1)
    doc = json.loads((tmp_path / "run" / "gate.json").read_text())
    assert len(doc["holdout_episodes"]) == 2 and doc["final"]["step"] == res.steps
    fit_rows = [g for g in doc["history"] if g.get("after") is None]
    assert [g["step"] for g in fit_rows] == sorted({*range(2, res.steps + 1, 2), res.steps})
    # The head-only stage at the end adds one row at the last step: the head the bundle ships.
    assert doc["history"][-1]["after"] == "head_stage" and doc["final"] == doc["history"][-1]
    final = doc["final"]
    assert final["frames"] == doc["frames"] > 0 and final["seconds"] < 10
    for k in ("pos_err_mm_median", "pos_err_mm_p90", "over_30mm", "gripper_agreement", "bacc", "f1_switch", "best_tau", "best_f1_switch"):
        assert np.isfinite(final[k]), k
