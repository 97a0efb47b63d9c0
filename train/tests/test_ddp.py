"""A 2-process DDP run (torchrun, gloo on CPU) of the real `fit` command, tiny model."""

import json
import os
import subprocess
import sys

import torch


def test_two_process_gloo_run(small_set, tmp_path):
    out = tmp_path / "ddp"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONWARNINGS": "ignore"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2",
           "-m", "sadp_train", "fit", str(small_set), "--tiny", "--epochs", "2", "--batch-size", "32", "--seed", "3",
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
