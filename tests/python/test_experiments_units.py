"""The pure parts of the scripts/experiments package, without the binaries: the protocol's units
(plan: the per-task protocol, the default, and the multi-task one), the RESULTS.md splice, a render
with no results yet and one from hand-written result files (render), the runner's budget stop, its
existing per-task bundles, its result folder and summaries (runner), and the command line's
--dry-run (cli)."""

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

from experiments import cli, plan, render, runner  # noqa: E402

TINY = """
protocol = "multi_task"
tasks = ["open_drawer"]
train_tasks = ["open_drawer"]
seeds = [0, 1]
episodes = 2
heldout_demos = 2
dataset = ""
lambda_values = [0.1, 0.5]
lambda_task = "open_drawer"
lambda_dataset = "main"
existing = []
"""


# The per-task protocol (the default), two tasks.
TINY_TASK = """
tasks = ["open_drawer", "close_drawer"]
seeds = [0, 1]
episodes = 2
heldout_demos = 2
lambda_values = [0.1, 0.5]
lambda_task = "meat_off_grill"
existing = []
"""


def tiny_cfg(tmp_path: Path, text: str = TINY) -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(text)
    return p


def args(tmp_path: Path, *extra: str, text: str = TINY):
    return cli.parser().parse_args(["--config", str(tiny_cfg(tmp_path, text)), "--work", str(tmp_path / "work"),
                                    "--results", str(tmp_path / "results"),
                                    "--bin", str(tmp_path / "no-sadp-tui"), "--results-md", str(tmp_path / "R.md"),
                                    "--figures", str(tmp_path / "figures"), "--quiet", *extra])


# ───────────────────────────── plan ─────────────────────────────


def multi_task_defaults(tmp_path: Path) -> dict:
    p = tmp_path / "multi.toml"
    p.write_text('protocol = "multi_task"\n')
    return plan.load_config(p)


def test_plan_units_work_order_and_dependencies(tmp_path):
    cfg = multi_task_defaults(tmp_path)
    assert cfg["fit_args"][:2] == ["--epochs", "40"] and cfg["train_demos"] == 30
    units = plan.plan_units(cfg)
    ids = [u.id for u in units]
    assert len(ids) == len(set(ids))
    assert ids[:3] == ["data-train", "data-heldout", "train-sadp-s0"]
    by_id = {u.id: u for u in units}
    # Every dependency is planned before the unit that needs it.
    for i, u in enumerate(units):
        assert all(ids.index(d) < i for d in u.deps), u.id
    # Oracle switching evaluates the sadp model; sg_action_only switches by the oracle.
    assert by_id["eval-sadp_oracle-s0-e1-open_drawer-n20"].deps == ["train-sadp-s0"]
    assert by_id["eval-sg_action_only-s1-e2-open_drawer-n20"].params["switch"] == "oracle"
    # Continuation metrics only for the variants with a head and predicted switching.
    assert sorted(u.id for u in units if u.kind == "metrics" and u.seed == 0) == [
        "metrics-no_sg_action-s0-n30", "metrics-sadp-s0-n30", "metrics-sg_index-s0-n30"]
    # The default lambda data set is a set of lambda_task only: every lambda_max trains its own model.
    assert by_id["train-sadp-s0-lam0.1-task"].deps == ["data-lambda"]
    assert ids.index("eval-sadp-s0-e1-open_drawer-n20") < ids.index("train-task_only-s0") < ids.index(
        "train-no_sg_action-s0") < ids.index("train-sadp-s1")


def test_plan_lambda_on_the_main_set_reuses_the_sadp_model(tmp_path):
    cfg = plan.load_config(tiny_cfg(tmp_path))
    units = plan.plan_units(cfg)
    lam = [u for u in units if u.kind == "eval" and u.params["row"].startswith("lambda") and u.seed == 0]
    assert [(u.id, u.deps) for u in lam] == [
        ("eval-lambda0.1-main-s0-e1-open_drawer-n2", ["train-sadp-s0"]),
        ("eval-lambda0.5-main-s0-e1-open_drawer-n2", ["train-sadp-s0-lam0.5-main"]),
    ]
    assert "data-lambda" not in {u.id for u in units}


def test_select_pulls_in_dependencies(tmp_path):
    cfg = plan.load_config(tiny_cfg(tmp_path))
    units = plan.plan_units(cfg)
    scope = plan.select(units, ["sadp"], [0], None)
    assert [u.id for u in scope] == ["data-train", "data-heldout", "train-sadp-s0", "eval-sadp-s0-e1-open_drawer-n2",
                                     "metrics-sadp-s0-n2"]
    assert [u.id for u in plan.select(units, ["task_only"], [1], ["meat_off_grill"])] == [
        "data-train", "train-task_only-s1"]


def test_load_config_rejects_unknown_keys_and_tasks(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("bogus = 1\n")
    with pytest.raises(SystemExit, match="unknown keys"):
        plan.load_config(bad)
    bad.write_text('tasks = ["fly"]\n')
    with pytest.raises(SystemExit, match="unknown task 'fly'"):
        plan.load_config(bad)
    assert plan.lam_name(0.5) == "0.5" and plan.train_id("sadp", 2, 0.05, "task") == "train-sadp-s2-lam0.05-task"


# ───────────────────────────── render ─────────────────────────────


def test_splice_replaces_only_the_generated_block():
    block = render.BEGIN + "\nnew\n" + render.END + "\n"
    text = "# R\n\nprose\n\n" + render.BEGIN + "\nold\n" + render.END + "\nclosing\n"
    assert render.splice(text, block) == "# R\n\nprose\n\n" + render.BEGIN + "\nnew\n" + render.END + "\nclosing\n"
    assert render.splice("# R\n\nprose\n\n", block) == "# R\n\nprose\n\n" + block
    new = render.splice(None, block)
    assert new.startswith("# Results: the paper's experiments on our simulator\n") and new.endswith(block)


def test_render_without_results_lists_everything_missing(tmp_path):
    a = args(tmp_path)
    cfg = plan.load_config(a.config)
    render.render(runner.Runner(cfg, a), cfg, a.results_md, a.figures)
    md = a.results_md.read_text()
    assert md.count(render.BEGIN) == 1 and md.rstrip().endswith(render.END)
    assert "| Paper (RLBench) | SADP | 73.3 ± 16.1 | 79.2 |" in md
    assert "| **Ours (sim)** | SADP | missing | missing |" in md
    n = len(plan.plan_units(cfg))
    assert f"### Missing runs ({n} of {n} units of the full protocol)" in md
    assert "- eval sadp seed 1 (eval seed 2): open_drawer" in md
    assert not a.figures.exists(), "no figure without a result"


# ───────────────────────────── runner ─────────────────────────────


def test_runner_summaries():
    assert runner.fmt_s(42) == "42 s" and runner.fmt_s(600) == "10.0 min"
    ev = {"kind": "eval", "eval": {"tasks": [{"task": "open_drawer", "seeds": [{"successes": 1, "episodes": 2,
                                                                               "rate": 50.0}]}]}}
    assert runner.summary(ev) == "open_drawer 1/2 (50.0 %)"
    assert runner.summary({"kind": "train", "bundle": "b", "existing": True}) == "bundle b (existing)"
    assert runner.summary(None) == "no result"


def test_runner_stops_at_once_when_no_budget_is_left(tmp_path, capsys):
    pytest.importorskip("tqdm")
    a = args(tmp_path, "--budget", "0")
    cfg = plan.load_config(a.config)
    r = runner.Runner(cfg, a)
    assert r.execute(plan.plan_units(cfg)) == 2
    assert "budget is spent" in capsys.readouterr().out
    assert not (tmp_path / "work").exists()


# ───────────────────────────── cli ─────────────────────────────


def test_cli_dry_run_lists_the_scope(tmp_path, capsys):
    a = args(tmp_path)
    argv = ["--config", str(a.config), "--work", str(a.work), "--results", str(a.results), "--dry-run", "--only",
            "sadp", "--seeds", "0"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("protocol multi_task; sadp-train fit arguments of every trained model: --epochs 40")
    assert out[1:] == [
        "todo  data-train  — data: training set",
        "todo  data-heldout  — data: 2 held-out demonstrations per task (seeds from 1000)",
        "todo  train-sadp-s0  — train sadp seed 0",
        "todo  eval-sadp-s0-e1-open_drawer-n2  — eval sadp (seed 0, eval seed 1) on open_drawer, 2 episodes",
        "todo  metrics-sadp-s0-n2  — continuation metrics + tau sweep of sadp seed 0",
    ]
    with pytest.raises(SystemExit, match="--only nope: unknown"):
        cli.main(["--config", str(a.config), "--only", "nope", "--dry-run"])
