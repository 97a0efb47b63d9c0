"""`sadp-experiments` (scripts/sadp_experiments/) on a tiny per-task protocol (one task, two episodes, a tiny network trained
for one epoch), in a temporary work folder, through the real binaries: each unit writes its JSON,
a second run skips every unit, RESULTS.md shows the paper's numbers beside ours with each cell
naming its runs and the missing runs listed, the figures are PNGs, prose outside the generated
block survives a re-render, an `[[existing]]` per-task bundle is used without training, and
`--budget 0` stops before any work. (The multi-task protocol's units: test_experiments_units.py.)"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from workspace_build import artifact

ROOT = Path(__file__).resolve().parents[2]
ENCODER = ROOT / "models" / "text-encoder" / "encoder.json"
# The console scripts `make setup` installs into the venv (train/ and scripts/ editable).
TOOLS = Path(sys.executable).parent


@pytest.fixture(autouse=True)
def installed():
    for what in (TOOLS / "sadp-experiments", TOOLS / "sadp-train", ENCODER):
        if not what.exists():
            pytest.fail(f"{what} is missing: run `make setup`")

TINY = """
protocol = "per_task"
tasks = ["open_drawer"]
seeds = [0, 1]
episodes = 2
max_steps = 20
train_demos = 2
heldout_demos = 2
heldout_seed = 1000
epochs = 1
fit_args = ["--tiny", "--threads", "1"]
lambda_values = [0.1, 0.5]
lambda_task = "open_drawer"
{existing}
"""


def run(tmp: Path, work: Path, *extra: str, existing: str = "existing = []") -> subprocess.CompletedProcess:
    cfg = tmp / f"tiny-{work.name}.toml"
    cfg.write_text(TINY.format(existing=existing))
    cmd = [str(TOOLS / "sadp-experiments"), "--config", str(cfg), "--work", str(work), "--results", str(work / "results"),
           "--bin", str(artifact("sadp-tui")), "--sadp-train", str(TOOLS / "sadp-train"),
           "--results-md", str(tmp / "RESULTS.md"), "--figures", str(tmp / "figures"), "--quiet", *extra]
    env = {k: v for k, v in os.environ.items() if k not in ("SADP_POLICY", "SADP_STORE")}
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env, timeout=600)


def ok(p: subprocess.CompletedProcess) -> str:
    assert p.returncode == 0, f"rc {p.returncode}\nstdout:\n{p.stdout}\nstderr:\n{p.stderr}"
    return p.stdout


def test_tiny_protocol_runs_resumes_and_renders(tmp_path):
    work = tmp_path / "work"
    out = ok(run(tmp_path, work, "--only", "sadp,lambda", "--seeds", "0"))
    assert "0 done already" in out, out
    res = work / "results"
    names = sorted(p.stem for p in res.glob("*.json"))
    assert names == sorted([
        "data-train-open_drawer", "data-heldout-open_drawer", "train-sadp-s0-open_drawer",
        "train-sadp-s0-open_drawer-lam0.5", "eval-sadp-s0-open_drawer-e1-n2", "metrics-sadp-s0-open_drawer-n2",
        "eval-lambda0.1-s0-open_drawer-e1-n2", "eval-lambda0.5-s0-open_drawer-e1-n2",
    ]), names

    ev = json.loads((res / "eval-sadp-s0-open_drawer-e1-n2.json").read_text())
    assert ev["eval"]["switch"] == "predicted"
    seed = ev["eval"]["tasks"][0]["seeds"][0]
    assert seed["episodes"] == 2 and 0 <= seed["successes"] <= 2
    train = json.loads((res / "train-sadp-s0-open_drawer.json").read_text())
    bundle = Path(train["bundle"])
    assert (bundle / "policy.json").is_file() and not train["existing"]
    assert ev["eval"]["policy"] == str(bundle), "the eval ran the unit's own bundle"
    data = json.loads((res / "data-train-open_drawer.json").read_text())
    assert data["tasks"] == ["open_drawer"] and data["attempts_per_task"] == 2
    assert train["provenance"]["dataset_manifest_sha256"] == data["manifest_sha256"]
    assert train["train_wall_s"] > 0 and train["train_invocations"] == 1
    gate = Path(train["run"]) / "gate.json"
    if gate.is_file():  # trainers from bundle format 2 on write the open-loop gate
        assert train["gate"] == json.loads(gate.read_text()), "the run's gate.json is in the result"
    fit = train["commands"][0]
    assert " fit " in fit and "--epochs 1 --tiny --threads 1" in fit and "--variant sadp --seed 0" in fit
    lam = json.loads((res / "train-sadp-s0-open_drawer-lam0.5.json").read_text())
    assert lam["provenance"]["lambda_max"] == 0.5
    lam01 = json.loads((res / "eval-lambda0.1-s0-open_drawer-e1-n2.json").read_text())
    assert lam01["eval"]["policy"] == str(bundle), "lambda 0.1 is the task's sadp model"
    met = json.loads((res / "metrics-sadp-s0-open_drawer-n2.json").read_text())
    assert "--task open_drawer" in met["commands"][0]
    row = met["metrics"]["tasks"]["open_drawer"]
    assert row["episodes"] == 2 and len(row["sweep"]) == 99
    assert all("--resume" not in c for c in train["commands"]), "a fresh run does not resume"

    md = (tmp_path / "RESULTS.md").read_text()
    assert "<!-- experiments:begin" in md and "<!-- experiments:end -->" in md
    assert "| Paper (RLBench) | SADP | 73.3 ± 16.1 | 79.2 |" in md, "paper Table I"
    assert "| Paper (RLBench) | OpenDrawer | 82.6 | 96.7 |" in md, "paper Table III"
    sadp_row = next(l for l in md.splitlines() if l.startswith("| **Ours (sim)** | SADP |"))
    assert f"{seed['rate']:.1f} (R" in sadp_row, sadp_row
    assert "| **Ours (sim)** | task_only (TARAD-like) | missing |" in md
    assert "- train task_only seed 0" in md and "- train sadp seed 1" in md, "missing runs listed"
    assert "eval-sadp-s0-open_drawer-e1-n2" in md, "the run list names the unit"
    assert "### Per-task models at a glance" in md
    assert next(l for l in md.splitlines() if l.startswith("| OpenDrawer | ")).startswith(f"| OpenDrawer | {seed['rate']:.1f} (R")
    for png in ["success_rates.png", "tau_sweep.png", "lambda_sensitivity.png"]:
        assert (tmp_path / "figures" / png).read_bytes().startswith(b"\x89PNG"), png

    # A second run finds everything done and runs nothing.
    stamps = {p.name: p.stat().st_mtime_ns for p in res.glob("*.json")}
    out = ok(run(tmp_path, work, "--only", "sadp,lambda", "--seeds", "0"))
    assert "8 done already, 0 to run" in out, out
    assert stamps == {p.name: p.stat().st_mtime_ns for p in res.glob("*.json")}

    # Prose outside the generated block survives a re-render.
    (tmp_path / "RESULTS.md").write_text("# Results\n\nOur prose.\n\n" + md[md.index("<!-- experiments:begin"):]
                                         + "\nClosing words.\n")
    ok(run(tmp_path, work, "--render-only"))
    again = (tmp_path / "RESULTS.md").read_text()
    assert again.startswith("# Results\n\nOur prose.\n") and again.rstrip().endswith("Closing words.")
    assert again.count("<!-- experiments:begin") == 1

    # An existing bundle stands for (sadp, seed 0): nothing is trained for it.
    work2 = tmp_path / "work2"
    existing = f'[[existing]]\nvariant = "sadp"\nseed = 0\ntask = "open_drawer"\nbundle = "{bundle}"\nrun = "elsewhere"\n'
    ok(run(tmp_path, work2, "--only", "sadp", "--seeds", "0", "--no-render", existing=existing))
    t2 = json.loads((work2 / "results" / "train-sadp-s0-open_drawer.json").read_text())
    assert t2["existing"] and t2["bundle"] == str(bundle) and t2["commands"] == []
    assert not (work2 / "runs").exists()

    # No budget left: nothing runs, exit code 2.
    p = run(tmp_path, tmp_path / "work3", "--budget", "0", "--no-render")
    assert p.returncode == 2 and "budget" in p.stdout, p.stdout + p.stderr
    assert not (tmp_path / "work3" / "results").exists()
