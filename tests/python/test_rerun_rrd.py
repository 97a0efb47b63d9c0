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


def chunk_columns(rrd: Path, entity: str) -> dict[str, list]:
    """Every non-static component column of `entity` (archetype:field → rows, one per step)."""
    cols: dict[str, list] = {}
    for chunk in rr.experimental.RrdReader(str(rrd)).stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        for name in rb.schema.names:
            if ":" in name:  # components, not the row ids and time columns
                cols.setdefault(name, []).extend(rb.column(name).to_pylist())
    return cols


def run_sim(tmp: Path, rrd_arg: str, steps: int = 10) -> subprocess.CompletedProcess:
    script = tmp / "sim.script"
    script.write_text(f'set_task "put the rubbish in the bin"\nplan\nplan_accept\nstep {steps}\nquit\n')
    env = dict(os.environ)
    return subprocess.run(
        [str(BIN), "--robot", "sim", "--no-policy", "--store", str(tmp / "data"), "--headless",
         "--script", str(script), "--rerun", rrd_arg],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )


@pytest.mark.skipif(not BIN.exists(), reason="build sadp-tui first (cargo build -p sadp-tui)")
def test_rrd_of_a_sim_rollout_has_the_arm_and_the_scene_objects(tmp_path):
    # The folder does not exist yet: the workstation makes it (`mkdir -p`).
    rrd = tmp_path / "new-folder" / "sim.rrd"
    out = run_sim(tmp_path, f"save={rrd}")
    assert out.returncode == 0, out.stderr
    assert rrd.exists()

    # The arm: six links (base → flange, UR5e DH) plus the tool, each step, from the base up.
    arm = chunk_columns(rrd, "/world/robot/arm")
    lengths = arm["Capsules3D:lengths"]
    assert len(lengths) == 10, "one arm per step"
    assert all(len(row) == 6 for row in lengths)
    # Link lengths are the DH distances whatever the joints: d1, a2, a3, d4, d5, d6.
    np.testing.assert_allclose(lengths[0], [0.1625, 0.425, 0.3922, 0.1333, 0.0997, 0.0996], atol=1e-4)
    np.testing.assert_allclose(arm["Capsules3D:translations"][0][0], [0, 0, 0], atol=1e-6)
    tool = chunk_columns(rrd, "/world/robot/arm/tool")
    np.testing.assert_allclose(tool["Capsules3D:lengths"][0], [0.15], atol=1e-4)
    fingers = chunk_columns(rrd, "/world/robot/fingers")
    assert all(len(row) == 3 for row in fingers["Capsules3D:lengths"])

    # The scene: the rubbish (one 4 cm cube on the table) and the bin (floor and walls).
    rubbish = chunk_columns(rrd, "/world/objects/rubbish")
    assert len(rubbish["Boxes3D:half_sizes"]) == 10
    np.testing.assert_allclose(rubbish["Boxes3D:half_sizes"][0], [[0.02, 0.02, 0.02]], atol=1e-6)
    x, y, z = rubbish["Boxes3D:centers"][0][0]
    assert 0.3 < x < 0.6 and -0.3 < y < 0.0 and abs(z - 0.02) < 0.005, (x, y, z)
    bin_ = chunk_columns(rrd, "/world/objects/bin")
    assert len(bin_["Boxes3D:half_sizes"][0]) >= 5, "floor and four walls"

    schema = str(rr.experimental.RrdReader(str(rrd)).stream().collect().schema())
    for column in ["ViewCoordinates:xyz", "TransformAxes3D:axis_length"]:
        assert column in schema, f"{column} missing:\n{schema}"


@pytest.mark.skipif(not BIN.exists(), reason="build sadp-tui first (cargo build -p sadp-tui)")
def test_an_unwritable_save_path_is_a_one_line_error_at_start(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    out = run_sim(tmp_path, f"save={blocker}/run.rrd", steps=1)
    assert out.returncode != 0
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "--rerun save=" in lines[0] and str(blocker) in lines[0], out.stderr
    assert not (tmp_path / "data" / "episodes").exists() or not any((tmp_path / "data" / "episodes").iterdir())
