"""Bundle export: layout, policy.json, and the parity fixtures reproduced the way the Rust
runtime will (policy.json + the three ONNX graphs of format 3 + numpy DDIM from policy.json's
schedule); `upgrade-bundle` from a format-2 bundle."""

import json

import numpy as np
import onnxruntime as ort
import pytest
import torch
from safetensors.numpy import load_file

from sadp_train.actions import compose
from sadp_train.dataset import TrainingSet
from sadp_train.export import write_bundle
from sadp_train.model import VARIANTS, ModelConfig, SADPPolicy


def runtime_step(bundle, fx, case):
    """A from-the-contract control step: normalise, encode, 10 DDIM steps, un-normalise."""
    pj = json.loads((bundle / "policy.json").read_text())
    nz = pj["normaliser"]

    def norm(x, key):
        lo, hi = np.asarray(nz[key]["min"], np.float32), np.asarray(nz[key]["max"], np.float32)
        return (2 * (x - lo) / (hi - lo) - 1).astype(np.float32)

    enc = ort.InferenceSession(str(bundle / pj["graphs"]["encoder"]["file"]), providers=["CPUExecutionProvider"])
    film = ort.InferenceSession(str(bundle / pj["graphs"]["film_step"]["file"]), providers=["CPUExecutionProvider"])
    den = ort.InferenceSession(str(bundle / pj["graphs"]["denoiser"]["file"]), providers=["CPUExecutionProvider"])
    feeds = {"points": norm(fx["points"][case : case + 1], "points"), "proprio": norm(fx["proprio"][case : case + 1], "proprio"),
             "task_emb": fx["task_emb"][case : case + 1]}
    for name in pj["graphs"]["encoder"]["inputs"][3:]:
        feeds[name] = fx[name][case : case + 1]
    assert sorted(i.name for i in enc.get_inputs()) == sorted(feeds)
    outs = dict(zip(pj["graphs"]["encoder"]["outputs"], enc.run(None, feeds)))
    sch = pj["scheduler"]
    acp = np.asarray(sch["alphas_cumprod"], np.float64)
    ratio = sch["num_train_timesteps"] // sch["num_inference_steps"]
    x = fx["noise"][case : case + 1].astype(np.float64)
    table = film.run(["film_step"], {"timestep": np.asarray(sch["timesteps"], np.int64)})[0]
    assert table.shape == (len(sch["timesteps"]), pj["dims"]["film"])
    for i, t in enumerate(sch["timesteps"]):
        f = (table[i][None] + outs["film_cond"]).astype(np.float32)
        eps = den.run(["eps"], {"sample": x.astype(np.float32), "film": f})[0].astype(np.float64)
        a_t = acp[t]
        a_prev = acp[t - ratio] if t - ratio >= 0 else 1.0
        x0 = np.clip((x - np.sqrt(1 - a_t) * eps) / np.sqrt(a_t), -1, 1)
        x = np.sqrt(a_prev) * x0 + np.sqrt(1 - a_prev) * eps
    lo, hi = np.asarray(nz["action"]["min"]), np.asarray(nz["action"]["max"])
    return (x + 1) / 2 * (hi - lo) + lo, outs.get("continuation"), outs["cond"]


@pytest.fixture(scope="module")
def data512(set512):
    return TrainingSet(set512, actions="absolute")


@pytest.fixture(scope="module")
def data512_rel(set512):
    return TrainingSet(set512, actions="relative")


CASES = [(v, "relative") for v in VARIANTS] + [("sadp", "absolute"), ("sg_index", "absolute")]


@pytest.mark.parametrize("variant,actions", CASES)
def test_bundle_parity(variant, actions, data512, data512_rel, tmp_path):
    data = data512 if actions == "absolute" else data512_rel
    torch.manual_seed(3)
    policy = SADPPolicy(ModelConfig.tiny(variant=variant, n_points=512, action_dim=data.dims["action"]))
    bundle = write_bundle(policy, data, tmp_path / "bundle", {"epochs": 0, "seed": 0, "dataset_manifest_sha256": data.manifest_sha256})
    names = sorted(p.name for p in bundle.iterdir())
    assert names == ["denoiser.onnx", "encoder.onnx", "film_step.onnx", "parity.json", "parity.safetensors", "policy.json", "weights.safetensors"]
    pj = json.loads((bundle / "policy.json").read_text())
    assert pj["format_version"] == 3 and pj["variant"] == variant and pj["tau"] == 0.2
    assert pj["graphs"]["denoiser"] == {"file": "denoiser.onnx", "inputs": ["sample", "film"], "outputs": ["eps"], "precision": "fp32"}
    assert pj["graphs"]["encoder"]["outputs"][:2] == ["cond", "film_cond"] and pj["dims"]["film"] == policy.denoiser.film_dim
    space = pj["action_space"]
    assert space["kind"] == actions and pj["action_names"] == space["names"] and space["step_limit_factor"] == 1.5
    assert space["names"] == (["dx", "dy", "dz", "rx", "ry", "rz", "gripper"] if actions == "relative" else ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"])
    assert (space.get("rotation"), space.get("reference")) == (("rotvec_base", "chained") if actions == "relative" else (None, None))
    assert space["max_step_m"] == pytest.approx(data.max_step_m) and space["max_step_m"] > 0
    assert pj["horizons"] == {"n_obs": 2, "horizon": 4, "n_act": 1}
    a_dim = 7 if actions == "relative" else 8
    assert pj["dims"]["proprio"] == 20 and pj["dims"]["action"] == a_dim and pj["dims"]["text"] == 384
    assert pj["scheduler"]["timesteps"] == list(range(90, -1, -10))
    assert pj["text_encoder"] == {"id": "synthetic-random", "dim": 384}
    assert pj["provenance"]["dataset_manifest_sha256"] == data512.manifest_sha256 and pj["provenance"]["git_revision"]
    fx = load_file(str(bundle / "parity.safetensors"))
    spec = json.loads((bundle / "parity.json").read_text())
    assert fx["points"].shape == (spec["cases"], 2, 512, 3) and fx["noise"].shape == (spec["cases"], 4, a_dim)
    assert fx["composed"].shape == (spec["cases"], 4, 8) and "composed" in spec["tensors"]
    assert ("continuation" in fx) == pj["has_continuation_head"]
    tol = spec["tolerance"]
    for case in range(spec["cases"]):
        action, cont, cond = runtime_step(bundle, fx, case)
        np.testing.assert_allclose(cond[0], fx["cond"][case], atol=tol["cond"]["atol"])
        np.testing.assert_allclose(action[0], fx["action"][case], atol=tol["action"]["atol"], rtol=tol["action"]["rtol"])
        if cont is not None:
            assert abs(float(cont[0]) - float(fx["continuation"][case])) <= tol["continuation"]["atol"]
            assert 0.0 < float(cont[0]) < 1.0
        # composed: the runtime's composition + clamp of this chunk from the observed TCP.
        np.testing.assert_allclose(compose(action[0], fx["proprio"][case, -1, 12:19], space), fx["composed"][case], atol=1e-5)
    # The references are not trivial: cases differ from each other.
    assert np.abs(fx["action"][0] - fx["action"][-1]).max() > 1e-4
    # The composed first step never exceeds the clamp.
    step = np.linalg.norm(fx["composed"][:, 0, :3] - fx["proprio"][:, -1, 12:15], axis=1)
    assert (step <= 1.5 * space["max_step_m"] + 1e-6).all()
    q = fx["composed"][..., 3:7]
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-6)
    assert (q[..., 0] >= 0).all()


def test_graph_inputs_are_static_except_batch(data512, tmp_path):
    policy = SADPPolicy(ModelConfig.tiny(n_points=512, action_dim=8))
    bundle = write_bundle(policy, data512, tmp_path / "b", {})
    enc = ort.InferenceSession(str(bundle / "encoder.onnx"), providers=["CPUExecutionProvider"])
    shapes = {i.name: i.shape for i in enc.get_inputs()}
    assert shapes["points"][1:] == [2, 512, 3] and shapes["proprio"][1:] == [2, 20] and shapes["subgoal_emb"][1:] == [384]
    den = ort.InferenceSession(str(bundle / "denoiser.onnx"), providers=["CPUExecutionProvider"])
    types = {i.name: i.type for i in den.get_inputs()}
    assert types == {"sample": "tensor(float)", "film": "tensor(float)"}
    assert [i.shape[1:] for i in den.get_inputs()] == [[4, 8], [policy.denoiser.film_dim]]
    film = ort.InferenceSession(str(bundle / "film_step.onnx"), providers=["CPUExecutionProvider"])
    assert [(i.name, i.type) for i in film.get_inputs()] == [("timestep", "tensor(int64)")]


def test_hoisted_film_is_the_denoiser(data512):
    """forward_film(film_step(t) + film_cond(c)) is the U-Net's forward on [step_emb(t); c]."""
    torch.manual_seed(5)
    for cfg in (ModelConfig.tiny(n_points=512), ModelConfig(action_dim=7, n_points=128)):
        den = SADPPolicy(cfg).eval().denoiser
        x, t, c = torch.randn(3, cfg.horizon, cfg.action_dim), torch.tensor([90, 40, 0]), torch.randn(3, cfg.cond_dim)
        with torch.no_grad():
            want = den(x, t, c)
            got = den.forward_film(x, den.film_step(t) + den.film_cond(c))
        assert torch.abs(want).max() > 1e-2
        torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
        assert den.film_dim == sum(2 * b.out_channels for b in den.blocks())


def _v2_bundle(policy, data, out):
    """A format-2 bundle as the shipped ones are: what `upgrade_bundle` reads (policy.json,
    weights.safetensors, parity fixtures and a gate.json)."""
    bundle = write_bundle(policy, data, out, {"epochs": 0, "seed": 0})
    pj = json.loads((bundle / "policy.json").read_text())
    pj["format_version"] = 2
    pj["graphs"]["denoiser"] = {"file": "denoiser.onnx", "inputs": ["sample", "timestep", "cond"], "outputs": ["eps"]}
    (bundle / "policy.json").write_text(json.dumps(pj))
    (bundle / "film_step.onnx").unlink()
    (bundle / "gate.json").write_text("{}")
    return bundle


def test_upgrade_bundle_rebuilds_format_3_from_the_weights(data512_rel, tmp_path):
    from sadp_train.cli import main
    from sadp_train.export import upgrade_bundle

    torch.manual_seed(7)
    policy = SADPPolicy(ModelConfig.tiny(n_points=512, action_dim=7))
    src = _v2_bundle(policy, data512_rel, tmp_path / "v2")
    before = {p.name: p.read_bytes() for p in src.iterdir()}
    report = upgrade_bundle(src, tmp_path / "v3")
    out = tmp_path / "v3"
    assert {p.name: p.read_bytes() for p in src.iterdir()} == before, "SRC unchanged"
    pj = json.loads((out / "policy.json").read_text())
    assert pj["format_version"] == 3 and (out / "film_step.onnx").is_file() and (out / "gate.json").is_file()
    assert pj["provenance"]["upgraded_from"]["format_version"] == 2
    # Same raw inputs and noise; the weights went through float16, so the references move a little.
    old, new = load_file(str(src / "parity.safetensors")), load_file(str(out / "parity.safetensors"))
    for k in ("points", "proprio", "task_emb", "noise"):
        np.testing.assert_array_equal(old[k], new[k])
    assert report["action_max_abs_diff_vs_src"] < 5e-3
    spec = json.loads((out / "parity.json").read_text())
    for case in range(spec["cases"]):
        action, _, _ = runtime_step(out, new, case)
        np.testing.assert_allclose(action[0], new["action"][case], atol=spec["tolerance"]["action"]["atol"], rtol=spec["tolerance"]["action"]["rtol"])
    # A format-3 bundle gets the current graphs again: same weights, so the same references to
    # float32 rounding; tau and the provenance are kept, with the upgrade chain noted.
    assert main(["upgrade-bundle", str(out), str(tmp_path / "v3b")]) == 0
    again = json.loads((tmp_path / "v3b" / "policy.json").read_text())
    assert again["format_version"] == 3 and again["tau"] == pj["tau"]
    assert again["provenance"]["upgraded_from"]["format_version"] == 3
    assert again["provenance"]["upgraded_from"]["upgraded_from"]["format_version"] == 2
    np.testing.assert_allclose(load_file(str(tmp_path / "v3b" / "parity.safetensors"))["action"], new["action"], atol=1e-5)
    # The CLI refuses a format-1 bundle (no weights to rebuild from) and a folder that is not a
    # bundle, in one line.
    pj1 = dict(pj, format_version=1)
    v1 = tmp_path / "v1"
    v1.mkdir()
    (v1 / "policy.json").write_text(json.dumps(pj1))
    assert main(["upgrade-bundle", str(v1), str(tmp_path / "v4")]) == 1
    assert main(["upgrade-bundle", str(tmp_path / "nothing"), str(tmp_path / "v5")]) == 1
    assert not (tmp_path / "v4").exists() and not (tmp_path / "v5").exists()


def test_int8_denoiser_is_refused_when_it_misses_the_parity_tolerance(data512_rel, tmp_path):
    """int8 dynamic quantisation is checked against the same tolerance as fp32; the tiny random
    network misses it (as the shipped bundles do: docs/PERFORMANCE.md), so nothing is written."""
    from sadp_train.errors import ExportError

    torch.manual_seed(7)
    policy = SADPPolicy(ModelConfig.tiny(n_points=512, action_dim=7))
    with pytest.raises(ExportError, match="int8 denoiser"):
        write_bundle(policy, data512_rel, tmp_path / "b", {}, precision="int8")
    assert not (tmp_path / "b").exists()


def test_bundle_tau_is_the_held_out_best_tau_else_the_papers():
    from sadp_train.export import bundle_tau

    tau, why = bundle_tau({"boundaries": 12, "best_f1_switch": 1.0, "best_tau": 0.4804, "f1_switch": 0.0, "frames": 159})
    assert tau == 0.48 and "held-out" in why and "159" in why
    assert bundle_tau({"boundaries": 0, "best_f1_switch": 0.0, "best_tau": 0.5})[0] == 0.2
    assert bundle_tau(None)[0] == 0.2
    # A head that fires at the paper's 0.2 on the held-out frames keeps 0.2 (not the best-F1 tau).
    tau, why = bundle_tau({"boundaries": 14, "best_f1_switch": 0.96, "best_tau": 0.569, "f1_switch": 0.74, "frames": 256})
    assert tau == 0.2 and "paper's value" in why and "0.74" in why and "0.569" in why
    assert bundle_tau({"boundaries": 14, "best_f1_switch": 0.9, "best_tau": 0.5, "f1_switch": 0.49, "frames": 256})[0] == 0.5
