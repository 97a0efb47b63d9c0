"""A 2-process DDP run (`fit --procs 2`: torch's elastic launcher, gloo on CPU) of the real `fit`
command, tiny model; and a failing one."""

import json
import os
import re
import subprocess
import sys

import torch


def test_two_process_gloo_run(small_set, tmp_path):
    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    cmd = [sys.executable, "-m", "sadp_train", "fit", str(small_set), "--procs", "2", "--tiny", "--epochs", "2", "--batch-size", "32", "--seed", "3",
           "--threads", "1", "--out", str(out), "--progress", "jsonl", "--no-export"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    events = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    start = next(e for e in events if e["event"] == "start")
    assert start["world_size"] == 2  # only rank 0 reports
    assert sum(e["event"] == "start" for e in events) == 1
    ckpt = torch.load(out / "checkpoint.pt", weights_only=False)
    assert ckpt["world_size"] == 2
    # Per-rank sharding: global batch 32 = 16 per rank; an epoch is ceil(ceil(N/2)/16) steps.
    n = start["samples"]
    steps_per_epoch = -(-(-(-n // 2)) // 16)
    assert ckpt["step"] == 2 * steps_per_epoch
    losses = [r["loss_action"] for r in ckpt["history"]]
    assert all(0 < v < 10 for v in losses)


def test_a_failing_process_is_named_in_one_line_each(tmp_path):
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    missing = tmp_path / "no-such-set"
    cmd = [sys.executable, "-m", "sadp_train", "fit", str(missing), "--procs", "2", "--tiny", "--out", str(tmp_path / "run")]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 1
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    # Each process that gets to the problem names it in a line of its own (the launcher stops the
    # other one when the first fails, so one or two lines); the launcher adds one summary line
    # naming each process's end, and no traceback.
    named = [line for line in lines if str(missing) in line]
    assert 1 <= len(named) <= 2 and all(line.startswith("sadp-train: DatasetError: ") and line.endswith(
        "dataset.safetensors not found (a training set is dataset.safetensors + manifest.json)") for line in named), proc.stderr
    summary = re.fullmatch(r"sadp-train: SadpTrainError: a training process failed \(rank 0: (.+), rank 1: (.+)\); "
                           r"its reason is printed above", lines[-1])
    assert summary, proc.stderr
    assert "exit 1" in summary.groups() and set(summary.groups()) <= {"exit 1", "stopped (signal 15)"}, proc.stderr
    assert "Traceback" not in proc.stderr
