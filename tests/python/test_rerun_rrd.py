"""A rollout saved with `sadp-tui --rerun save=FILE` holds the entities of DESIGN.md §4.9, and
its p_t series (`scores/continuation`) equals the scores recorded in the episode file.

The policy is an untrained tiny SADP bundle written by sadp_train (the weights do not matter:
the test compares what the workstation logged with what it recorded, step by step). It runs on
the kinematic stand-in robot: the simulator rightly refuses the untrained policy's unreachable
targets, the stand-in reports them as clamps and keeps stepping."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "debug" / "sadp-tui"
ENCODER = ROOT / "models" / "text-encoder"

rr = pytest.importorskip("rerun")


def tiny_bundle(tmp: Path) -> Path:
    import torch

    from sadp_train.dataset import TrainingSet
    from sadp_train.export import write_bundle
    from sadp_train.model import ModelConfig, SADPPolicy
    from sadp_train.synthetic import write_synthetic

    torch.manual_seed(0)
    data = TrainingSet(write_synthetic(tmp / "set", episodes=3, points=512, seed=2))
    policy = SADPPolicy(ModelConfig.tiny(variant="sadp", n_points=512, action_dim=data.dims["action"]))
    bundle = write_bundle(policy, data, tmp / "bundle", {"epochs": 0, "seed": 0})
    # The synthetic set names a random text encoder; the bundle runs with the real one (same dim).
    spec = json.loads((ENCODER / "encoder.json").read_text())
    pj_path = bundle / "policy.json"
    pj = json.loads(pj_path.read_text())
    pj["text_encoder"] = {"id": spec["id"], "dim": spec["dim"]}
    pj_path.write_text(json.dumps(pj, indent=2))
    return bundle


def recorded_scores(mcap_path: Path) -> list[tuple[int, float | None]]:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    out = []
    with open(mcap_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _msg, frame in reader.iter_decoded_messages(topics=["/sadp/frame"]):
            out.append((frame.step, frame.p_t if frame.HasField("p_t") else None))
    return out


def logged_series(rrd: Path, entity: str) -> dict[int, float]:
    series = {}
    for chunk in rr.experimental.RrdReader(str(rrd)).stream().to_chunks():
        if chunk.entity_path != entity:
            continue
        rb = chunk.to_record_batch()
        if chunk.is_static or "step" not in rb.schema.names or "Scalars:scalars" not in rb.schema.names:
            continue  # the static SeriesLines style, not a sample
        steps = rb.column("step").to_pylist()
        values = rb.column("Scalars:scalars").to_pylist()
        for s, v in zip(steps, values):
            series[int(s)] = float(v[0])
    return series


@pytest.mark.skipif(not BIN.exists(), reason="build sadp-tui first (cargo build -p sadp-tui)")
@pytest.mark.skipif(not (ENCODER / "encoder.json").exists(), reason="make setup exports the text encoder")
def test_rrd_has_the_entities_and_the_recorded_scores(tmp_path):
    bundle = tiny_bundle(tmp_path)
    rrd = tmp_path / "rollout.rrd"
    data = tmp_path / "data"
    script = tmp_path / "rollout.script"
    script.write_text(
        'set_task "put the rubbish in the bin"\nplan\nplan_accept\nstep 25\nforce_switch\nstep 5\nsave_episode\nquit\n'
    )
    env = dict(os.environ)
    env.setdefault(
        "ORT_DYLIB_PATH",
        str(ROOT / ".venv/lib/python3.11/site-packages/onnxruntime/capi/libonnxruntime.so.1.31.1"),
    )
    out = subprocess.run(
        [str(BIN), "--robot", "kinematic", "--store", str(data), "--headless", "--script", str(script),
         "--policy", str(bundle), "--rerun", f"save={rrd}"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )
    assert out.returncode == 0, out.stderr
    assert rrd.exists()

    schema = rr.experimental.RrdReader(str(rrd)).stream().collect().schema()
    text = str(schema)
    for entity in ["/world/robot/tcp", "/world/target_points", "/scores/continuation", "/scores/tau",
                   "/subgoal", "/events"]:
        assert entity in text, f"{entity} missing from the recording:\n{text}"

    episodes = sorted((data / "episodes").glob("*.mcap"))
    assert len(episodes) == 1
    recorded = recorded_scores(episodes[0])
    assert len(recorded) == 30
    assert all(p is not None for _, p in recorded), "a policy with a head scores every frame"
    logged = logged_series(rrd, "/scores/continuation")
    assert sorted(logged) == [s for s, _ in recorded]
    np.testing.assert_array_equal(
        np.array([logged[s] for s, _ in recorded], dtype=np.float32),
        np.array([p for _, p in recorded], dtype=np.float32),
    )
    tau = logged_series(rrd, "/scores/tau")
    assert len(tau) == 30 and all(abs(v - 0.2) < 1e-6 for v in tau.values())
