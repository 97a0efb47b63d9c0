"""scripts/calibrate-tau.sh: the closed-loop sweep of `sadp-tui eval --tau` on validation scenes,
and the choice it writes into a bundle's policy.json (docs/FORMATS.md, `tau_calibration`)."""

import json
import os
import shutil
import subprocess
from pathlib import Path

from workspace_build import artifact

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "calibrate-tau.sh"


def calibrate(bundle: Path, taus: str, write: str = "1", task: str = "open_drawer", robot: str = "sim"):
    env = dict(os.environ, SADP_TUI=str(artifact("sadp-tui")), SADP_CALIBRATE_TAUS=taus,
               SADP_CALIBRATE_SEEDS="4", SADP_CALIBRATE_EPISODES="2", SADP_CALIBRATE_WRITE=write,
               SADP_CALIBRATE_ROBOT=robot)
    env.pop("SADP_STORE", None)
    return subprocess.run([str(SCRIPT), task, str(bundle)], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=900)


def test_the_sweep_keeps_the_tau_with_most_successes_and_records_every_candidate(tmp_path):
    bundle = tmp_path / "open_drawer"
    shutil.copytree(ROOT / "policies" / "open_drawer", bundle)
    before = json.loads((bundle / "policy.json").read_text())
    untouched = (bundle / "policy.json").read_bytes()

    dry = calibrate(bundle, "0.2,0.95", write="0")
    assert dry.returncode == 0, dry.stderr
    assert (bundle / "policy.json").read_bytes() == untouched, "SADP_CALIBRATE_WRITE=0 must not write"
    assert "open_drawer tau 0.20: " in dry.stdout and "open_drawer tau 0.95: " in dry.stdout
    assert "written" not in dry.stdout

    run = calibrate(bundle, "0.2,0.95")
    assert run.returncode == 0, run.stderr
    after = json.loads((bundle / "policy.json").read_text())
    cal = after["provenance"]["tau_calibration"]
    assert [c["tau"] for c in cal["candidates"]] == [0.2, 0.95]
    assert all(c["episodes"] == 2 and c["robot"] == "sim" and 0 <= c["successes"] <= 2 for c in cal["candidates"])
    best = max(cal["candidates"], key=lambda c: (c["successes"], -c["tau"]))
    assert after["tau"] == cal["chosen"] == best["tau"]
    assert cal["seeds"] == [4] and cal["episodes_per_seed"] == 2 and cal["tau_before"] == before["tau"]
    assert after["provenance"]["tau_choice"].startswith(f"{best['tau']}: closed-loop calibration")
    # Nothing else in the bundle's description changes.
    for key in before:
        if key not in ("tau", "provenance"):
            assert after[key] == before[key], key
    for key in before["provenance"]:
        if key not in ("tau_choice", "tau_calibration"):
            assert after["provenance"][key] == before["provenance"][key], key
    # The bundle still loads, with the chosen threshold.
    env = dict(os.environ)
    env.pop("SADP_STORE", None)
    ev = subprocess.run([str(artifact("sadp-tui")), "--store", str(tmp_path / "store"), "eval", "--task", "open_drawer",
                         "--policy", str(bundle), "--seeds", "4", "--episodes", "1", "--json", str(tmp_path / "e.json")],
                        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert ev.returncode == 0, ev.stderr
    assert json.loads((tmp_path / "e.json").read_text())["tasks"][0]["tau"] == best["tau"]


def test_a_folder_without_a_bundle_and_a_bad_tau_are_refused_in_one_line(tmp_path):
    run = calibrate(tmp_path, "0.2")
    assert run.returncode == 1
    assert run.stderr.strip().count("\n") == 0 and "is not a policy bundle (no policy.json)" in run.stderr
    bundle = tmp_path / "b"
    shutil.copytree(ROOT / "policies" / "open_drawer", bundle)
    run = calibrate(bundle, "0.2,1.5")
    assert run.returncode == 1
    assert run.stderr.strip().count("\n") == 0, run.stderr
    assert "eval --tau 1.5 failed: sadp-tui: --tau 1.5: the threshold must be in [0, 1]" in run.stderr
    untouched = (bundle / "policy.json").read_bytes()
    run = calibrate(bundle, "0.2", robot="mars")
    assert run.returncode == 1 and run.stderr.strip().count("\n") == 0
    assert "eval --tau 0.2 failed: error: invalid value 'mars'" in run.stderr
    assert (bundle / "policy.json").read_bytes() == untouched
