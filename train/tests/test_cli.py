"""The command line: help, and one clear error line (exit 1) on a bad training set."""

import subprocess
import sys


def _run(*args):
    return subprocess.run([sys.executable, "-m", "sadp_train", *args], capture_output=True, text=True, timeout=120)


def test_help_lists_the_subcommands():
    p = _run("--help")
    assert p.returncode == 0
    for sub in ("export-text-encoder", "fit", "export"):
        assert sub in p.stdout
    fit = _run("fit", "--help")
    for opt in ("--variant", "--epochs", "--seed", "--resume", "--lambda-max", "--down-dims", "--bf16", "--out",
                "--actions", "--noise-draws", "--points", "--holdout", "--val", "--tau", "--init"):
        assert opt in fit.stdout


def test_bad_dataset_is_one_clear_line(tmp_path):
    (tmp_path / "manifest.json").write_text("{}")
    p = _run("fit", str(tmp_path), "--out", str(tmp_path / "run"), "--tiny", "--progress", "none")
    assert p.returncode == 1
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    assert lines[-1].startswith("sadp-train: DatasetError:") and "dataset.safetensors not found" in lines[-1]
