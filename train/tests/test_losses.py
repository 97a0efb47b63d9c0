"""Focal loss, lambda warm-up, learning-rate schedule."""

import math

import pytest
import torch

from sadp_train.losses import cosine_lr_factor, focal_loss, lambda_at


def hand_focal(p, y, beta=0.25, gamma=2.0):
    return -beta * (1 - p) ** gamma * y * math.log(p) - (1 - beta) * p ** gamma * (1 - y) * math.log(1 - p)


def test_focal_loss_matches_hand_computation():
    # p = 0.5: y = 1 -> 0.25 * 0.25 * ln 2 ; y = 0 -> 0.75 * 0.25 * ln 2
    assert focal_loss(torch.tensor([0.0]), torch.tensor([1.0])).item() == pytest.approx(0.0625 * math.log(2), rel=1e-6)
    assert focal_loss(torch.tensor([0.0]), torch.tensor([0.0])).item() == pytest.approx(0.1875 * math.log(2), rel=1e-6)
    logits = torch.tensor([2.0, -1.0, 0.3, -3.0])
    ys = torch.tensor([1.0, 0.0, 0.0, 1.0])
    ps = torch.sigmoid(logits).tolist()
    want = sum(hand_focal(p, y) for p, y in zip(ps, ys.tolist())) / 4
    assert focal_loss(logits, ys).item() == pytest.approx(want, rel=1e-5)


def test_focal_loss_weights_the_boundary_class_and_is_stable():
    # A confident wrong answer on a boundary (y = 0) costs more than on a continue frame (y = 1).
    assert focal_loss(torch.tensor([3.0]), torch.tensor([0.0])) > focal_loss(torch.tensor([-3.0]), torch.tensor([1.0]))
    big = focal_loss(torch.tensor([80.0, -80.0]), torch.tensor([0.0, 1.0]))
    assert torch.isfinite(big)


def test_lambda_ramps_over_the_first_half_then_stays():
    assert lambda_at(0, 1000, 0.1) == 0.0
    assert lambda_at(250, 1000, 0.1) == pytest.approx(0.05)
    assert lambda_at(500, 1000, 0.1) == pytest.approx(0.1)
    assert lambda_at(999, 1000, 0.1) == pytest.approx(0.1)
    vals = [lambda_at(s, 1000, 0.2) for s in range(0, 1000, 50)]
    assert vals == sorted(vals) and max(vals) == pytest.approx(0.2)


def test_cosine_schedule_with_warmup():
    assert cosine_lr_factor(0, 100, 10) == 0.0
    assert cosine_lr_factor(5, 100, 10) == pytest.approx(0.5)
    assert cosine_lr_factor(10, 100, 10) == pytest.approx(1.0)
    assert cosine_lr_factor(55, 100, 10) == pytest.approx(0.5)
    assert cosine_lr_factor(100, 100, 10) == pytest.approx(0.0, abs=1e-12)
