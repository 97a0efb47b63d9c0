"""The dense denoiser (dense_unet.py) is the U-Net's forward_film, in PyTorch and in onnxruntime,
for the network shapes bundles use, and it exports without convolutions or dynamic shapes."""

from __future__ import annotations

import collections
import warnings

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from sadp_train.dense_unet import DenseUnet1D, dense_affine
from sadp_train.model import ModelConfig, SADPPolicy

CONFIGS = {
    "per-task": ModelConfig(action_dim=7, n_points=128),  # down_dims (32, 64): the shipped bundles
    "tiny-3-levels": ModelConfig.tiny(action_dim=8),  # (16, 32, 64): lengths 4, 2, 1
    "one-level-kernel-3": ModelConfig.tiny(action_dim=7, down_dims=(16,), kernel=3, groups=4),
    "multi-task-v1": ModelConfig(down_dims=(32, 64, 128), step_embed_dim=64),
}


def _randomised(cfg: ModelConfig, seed: int) -> torch.nn.Module:
    """The denoiser with every parameter drawn (GroupNorm weights away from 1, biases from 0)."""
    torch.manual_seed(seed)
    den = SADPPolicy(cfg).eval().denoiser
    with torch.no_grad():
        for p in den.parameters():
            p.normal_(0.0, 0.2).add_(torch.sign(p) * 0.05)
    return den


def test_dense_affine_reads_the_matrix_and_bias_of_an_affine_map():
    torch.manual_seed(0)
    conv = torch.nn.Conv1d(3, 5, 3, stride=2, padding=1).double()
    f = lambda z: conv(z.reshape(-1, 3, 4)).flatten(1)  # noqa: E731
    w, b = dense_affine(f, 12)
    assert w.shape == (10, 12) and b.shape == (10,)
    z = torch.randn(6, 12, dtype=torch.float64)
    torch.testing.assert_close(z @ w.T + b, f(z))


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_dense_denoiser_is_forward_film(name):
    cfg = CONFIGS[name]
    den = _randomised(cfg, seed=3)
    dense = DenseUnet1D(den, cfg.horizon).eval()
    x, film = torch.randn(5, cfg.horizon, cfg.action_dim), torch.randn(5, den.film_dim)
    before = {k: v.clone() for k, v in den.state_dict().items()}
    with torch.no_grad():
        want, got = den.forward_film(x, film), dense(x, film)
    assert float(want.abs().max()) > 1e-2
    torch.testing.assert_close(got, want, atol=2e-5, rtol=1e-5)
    after = den.state_dict()
    assert all(torch.equal(before[k], after[k]) and after[k].dtype == before[k].dtype for k in before), "the U-Net is not changed"


@pytest.mark.parametrize("name", ["per-task", "tiny-3-levels"])
def test_dense_denoiser_graph_runs_in_onnxruntime_without_convolutions(name, tmp_path):
    cfg = CONFIGS[name]
    den = _randomised(cfg, seed=4)
    dense = DenseUnet1D(den, cfg.horizon).eval()
    path = tmp_path / "denoiser.onnx"
    x, film = torch.randn(3, cfg.horizon, cfg.action_dim), torch.randn(3, den.film_dim)
    with torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(dense, (x[:1], film[:1]), str(path), input_names=["sample", "film"], output_names=["eps"], opset_version=17,
                          dynamic_axes={"sample": {0: "batch"}, "film": {0: "batch"}, "eps": {0: "batch"}}, dynamo=False)
    ops = collections.Counter(n.op_type for n in onnx.load(str(path)).graph.node)
    assert not {"Conv", "ConvTranspose", "InstanceNormalization", "Shape", "Transpose"} & set(ops), ops
    assert ops["LayerNormalization"] == ops["Softplus"], "one node per GroupNorm"
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    for rows in (slice(0, 1), slice(None)):  # the runtime's batch 1 and a batch of 3
        got = sess.run(["eps"], {"sample": x[rows].numpy(), "film": film[rows].numpy()})[0]
        with torch.no_grad():
            want = den.forward_film(x[rows], film[rows]).numpy()
        np.testing.assert_allclose(got, want, atol=2e-5, rtol=1e-5)
