"""The pure parts of the scripts/experiments package, without the binaries: the protocol's units
(plan: the per-task protocol, the default, and the multi-task one), the RESULTS.md splice, a render
with no results yet and one from hand-written result files (render), the runner's budget stop, its
existing per-task bundles, its result folder and summaries (runner), and the command line's
--dry-run (cli)."""

import json
from pathlib import Path

import pytest

from sadp_experiments import cli, plan, render, runner

ROOT = Path(__file__).resolve().parents[2]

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


# ───────────────────────────── the per-task protocol ─────────────────────────────


def task_units(tmp_path: Path) -> tuple[dict, list, dict]:
    cfg = plan.load_config(tiny_cfg(tmp_path, TINY_TASK))
    units = plan.plan_units(cfg)
    return cfg, units, {u.id: u for u in units}


def test_per_task_is_the_default_protocol_with_the_trainer_defaults():
    cfg = plan.load_config(None)
    assert cfg["protocol"] == "per_task" and cfg["fit_args"] == [] and cfg["epochs"] is None
    assert cfg["train_demos"] == 40, "as scripts/task-policies.sh makes the shipped per-task bundles"
    ids = [u.id for u in plan.plan_units(cfg)]
    assert ids[:5] == ["data-train-put_rubbish_in_bin", "data-heldout-put_rubbish_in_bin",
                       "train-sadp-s0-put_rubbish_in_bin", "eval-sadp-s0-put_rubbish_in_bin-e1-n20",
                       "metrics-sadp-s0-put_rubbish_in_bin-n30"]
    assert "data-train" not in ids and "train-sadp-s0" not in ids
    # The shipped per-task bundles stand for (sadp, 0, task); policies/default only for multi_task.
    ex = {(e["variant"], e["seed"], e.get("task")): e["bundle"] for e in cfg["existing"]}
    assert all(ex[("sadp", 0, t)] == f"policies/{t}" for t in plan.PAPER_TASKS)


def test_per_task_units_ids_and_dependencies(tmp_path):
    cfg, units, by_id = task_units(tmp_path)
    ids = [u.id for u in units]
    assert len(ids) == len(set(ids))
    for i, u in enumerate(units):
        assert all(ids.index(d) < i for d in u.deps), u.id
    for task in ("open_drawer", "close_drawer"):
        tr = by_id[f"train-sadp-s0-{task}"]
        assert tr.deps == [f"data-train-{task}"] and tr.params["dataset"] == f"train-{task}"
        assert tr.params["task"] == task and tr.params["lambda_max"] is None
        assert by_id[f"data-train-{task}"].params["task"] == task
        # A task's evaluations (predicted and oracle switching) run its own model, on that task only.
        for row in ("sadp", "sadp_oracle"):
            ev = by_id[f"eval-{row}-s1-{task}-e2-n2"]
            assert ev.deps == [f"train-sadp-s1-{task}"] and ev.params["task"] == task
        assert by_id[f"eval-sg_action_only-s0-{task}-e1-n2"].deps == [f"train-sg_action_only-s0-{task}"]
        # Continuation metrics per (variant, seed, task) on that task's held-out demonstrations.
        assert by_id[f"metrics-sadp-s0-{task}-n2"].deps == [f"train-sadp-s0-{task}", f"data-heldout-{task}"]
        assert by_id[f"metrics-sadp-s0-{task}-n2"].params["heldout"] == f"data-heldout-{task}"
    evals = [u for u in units if u.kind == "eval"]
    assert all(u.deps == [u.params["train"]] and by_id[u.params["train"]].params["task"] == u.params["task"]
               for u in evals)
    assert sorted(u.id for u in units if u.kind == "metrics" and u.seed == 0) == sorted(
        f"metrics-{v}-s0-{t}-n2" for v in ("sadp", "no_sg_action", "sg_index") for t in ("open_drawer", "close_drawer"))
    # Work order: sadp and task_only on every task, then oracle switching, ablations, lambda, seed 1.
    assert ids.index("eval-sadp-s0-close_drawer-e1-n2") < ids.index("train-task_only-s0-open_drawer") < ids.index(
        "eval-sadp_oracle-s0-open_drawer-e1-n2") < ids.index("train-no_sg_action-s0-open_drawer") < ids.index(
        "train-sadp-s0-meat_off_grill-lam0.5") < ids.index("train-sadp-s1-open_drawer")
    # No unit of the multi-task protocol.
    assert not {"data-train", "data-heldout", "train-sadp-s0"} & set(ids)


def test_per_task_lambda_runs_on_the_lambda_tasks_own_model(tmp_path):
    cfg, units, by_id = task_units(tmp_path)
    lam = [(u.id, u.deps) for u in units if u.kind == "eval" and u.params["row"].startswith("lambda") and u.seed == 0]
    assert lam == [("eval-lambda0.1-s0-meat_off_grill-e1-n2", ["train-sadp-s0-meat_off_grill"]),
                   ("eval-lambda0.5-s0-meat_off_grill-e1-n2", ["train-sadp-s0-meat_off_grill-lam0.5"])]
    assert by_id["train-sadp-s0-meat_off_grill-lam0.5"].deps == ["data-train-meat_off_grill"]
    assert by_id["train-sadp-s0-meat_off_grill-lam0.5"].params["lambda_max"] == 0.5
    assert plan.train_id("sadp", 2, 0.05, task="open_drawer") == "train-sadp-s2-open_drawer-lam0.05"


def test_per_task_select_by_only_seeds_and_tasks(tmp_path):
    cfg, units, _ = task_units(tmp_path)
    scope = [u.id for u in plan.select(units, ["sadp"], [0], None)]
    assert scope == ["data-train-open_drawer", "data-heldout-open_drawer", "train-sadp-s0-open_drawer",
                     "eval-sadp-s0-open_drawer-e1-n2", "metrics-sadp-s0-open_drawer-n2",
                     "data-train-close_drawer", "data-heldout-close_drawer", "train-sadp-s0-close_drawer",
                     "eval-sadp-s0-close_drawer-e1-n2", "metrics-sadp-s0-close_drawer-n2"]
    # --tasks selects the task's own model, data and metrics, nothing of another task.
    assert [u.id for u in plan.select(units, ["task_only", "sadp_oracle"], [1], ["close_drawer"])] == [
        "data-train-close_drawer", "train-sadp-s1-close_drawer", "train-task_only-s1-close_drawer",
        "eval-task_only-s1-close_drawer-e2-n2", "eval-sadp_oracle-s1-close_drawer-e2-n2"]
    assert [u.id for u in plan.select(units, ["metrics"], [0], ["open_drawer"])] == [
        "data-train-open_drawer", "data-heldout-open_drawer", "train-sadp-s0-open_drawer", "metrics-sadp-s0-open_drawer-n2",
        "train-no_sg_action-s0-open_drawer", "metrics-no_sg_action-s0-open_drawer-n2",
        "train-sg_index-s0-open_drawer", "metrics-sg_index-s0-open_drawer-n2"]
    # Lambda on meat_off_grill: out of scope for --tasks open_drawer, in scope with its task.
    assert plan.select(units, ["lambda"], [0], ["open_drawer"]) == []
    assert {u.id for u in plan.select(units, ["lambda"], [0], ["meat_off_grill"])} == {
        "data-train-meat_off_grill", "train-sadp-s0-meat_off_grill", "train-sadp-s0-meat_off_grill-lam0.5",
        "eval-lambda0.1-s0-meat_off_grill-e1-n2", "eval-lambda0.5-s0-meat_off_grill-e1-n2"}


def test_load_config_checks_the_protocol_and_epochs(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('protocol = "both"\n')
    with pytest.raises(SystemExit, match="protocol must be one of per_task, multi_task"):
        plan.load_config(bad)
    bad.write_text('epochs = 5\nfit_args = ["--epochs", "3"]\n')
    with pytest.raises(SystemExit, match="epochs once"):
        plan.load_config(bad)
    bad.write_text('protocol = "multi_task"\nepochs = 5\n')
    with pytest.raises(SystemExit, match="per_task key"):
        plan.load_config(bad)


def test_per_task_fit_args_pass_only_epochs_and_the_config(tmp_path):
    a = args(tmp_path, text=TINY_TASK)
    r = runner.Runner(plan.load_config(a.config), a)
    assert r.fit_args() == []
    a = args(tmp_path, text=TINY_TASK + 'epochs = 7\nfit_args = ["--bf16", "--points", 256]\n')
    r = runner.Runner(plan.load_config(a.config), a)
    assert r.fit_args() == ["--epochs", "7", "--bf16", "--points", "256"]


def fake_bundle(folder: Path, task: str, gate: dict | None = None) -> Path:
    folder.mkdir(parents=True)
    (folder / "policy.json").write_text(json.dumps({"variant": "sadp", "provenance": {
        "epochs": 100, "steps": 1234, "dataset_manifest_sha256": "abc",
        "gate": {"pos_err_mm_median": 9.0, "train_seconds": 2400.0}}}))
    if gate is not None:
        (folder / "gate.json").write_text(json.dumps(gate))
    return folder


GATE = {"tau": 0.2, "frames": 256, "holdout_episodes": 4, "history": [],
        "final": {"step": 1234, "pos_err_mm_median": 3.25, "pos_err_mm_p90": 11.5, "over_30mm": 0.02,
                  "gripper_agreement": 0.97, "bacc": 0.91, "f1_switch": 0.8,
                  "best_tau": 0.48, "best_f1_switch": 0.95}}


def test_existing_per_task_bundles_stand_in_for_training(tmp_path, capsys):
    b_open = fake_bundle(tmp_path / "policies" / "open_drawer", "open_drawer", GATE)
    extra = (f'[[existing]]\nvariant = "sadp"\nseed = 0\ntask = "open_drawer"\nbundle = "{b_open}"\nrun = "elsewhere"\n'
             f'wall_s = 1800\n'
             f'[[existing]]\nvariant = "sadp"\nseed = 0\nbundle = "{b_open}"\nrun = "multi-task"\n')
    a = args(tmp_path, text=TINY_TASK.replace("existing = []\n", "") + extra)
    cfg = plan.load_config(a.config)
    r = runner.Runner(cfg, a)
    assert r.existing_for("sadp", 0, "open_drawer")["run"] == "elsewhere"
    assert r.existing_for("sadp", 0, "close_drawer") is None, "an entry without task is a multi-task bundle"
    assert r.existing_for("sadp", 1, "open_drawer") is None and r.existing_for("task_only", 0, "open_drawer") is None
    units = {u.id: u for u in plan.plan_units(cfg)}
    r.do_train(units["train-sadp-s0-open_drawer"], lambda u: None)  # no training: the bundle is used as it is
    res = r.result("train-sadp-s0-open_drawer")
    assert res["existing"] and res["commands"] == [] and res["bundle"] == str(b_open)
    assert res["gate"]["final"]["pos_err_mm_median"] == 3.25 and res["train_wall_s"] == 1800
    assert (tmp_path / "results" / "train-sadp-s0-open_drawer.json").is_file()
    assert not (tmp_path / "work" / "runs").exists()
    # A bundle without gate.json: the gate row of its provenance.
    b_close = fake_bundle(tmp_path / "policies" / "close_drawer", "close_drawer")
    a = args(tmp_path, text=TINY_TASK.replace("existing = []\n", "") +
             f'[[existing]]\nvariant = "sadp"\nseed = 0\ntask = "close_drawer"\nbundle = "{b_close}"\n')
    r = runner.Runner(plan.load_config(a.config), a)
    r.do_train(units["train-sadp-s0-close_drawer"], lambda u: None)
    res = r.result("train-sadp-s0-close_drawer")
    assert res["gate"]["final"] == {"pos_err_mm_median": 9.0, "train_seconds": 2400.0}
    assert res["train_wall_s"] == 2400.0, "the trainer's training time when the entry gives none"
    # The dry run finds it done and names the bundle.
    capsys.readouterr()
    assert cli.main(["--config", str(a.config), "--work", str(a.work), "--results", str(a.results), "--dry-run",
                     "--only", "sadp", "--seeds", "0", "--tasks", "close_drawer"]) == 0
    out = capsys.readouterr().out
    assert "done  train-sadp-s0-close_drawer  — train sadp seed 0 on close_drawer [existing bundle" in out
    assert "todo  eval-sadp-s0-close_drawer-e1-n2" in out and "open_drawer" not in out


def test_missing_existing_bundle_says_ship_it(tmp_path):
    a = args(tmp_path, text=TINY_TASK.replace("existing = []\n", "") +
             '[[existing]]\nvariant = "sadp"\nseed = 0\ntask = "open_drawer"\nbundle = "policies/no_such_task"\n')
    cfg = plan.load_config(a.config)
    units = {u.id: u for u in plan.plan_units(cfg)}
    with pytest.raises(runner.UnitFailed, match="task open_drawer, but it holds no policy.json: ship it first"):
        runner.Runner(cfg, a).do_train(units["train-sadp-s0-open_drawer"], lambda u: None)


def test_an_optional_existing_bundle_that_is_not_there_is_trained_instead(tmp_path):
    a = args(tmp_path, text=TINY_TASK.replace("existing = []\n", "") +
             '[[existing]]\nvariant = "sadp"\nseed = 0\ntask = "open_drawer"\nbundle = "policies/no_such_task"\n'
             'optional = true\n')
    r = runner.Runner(plan.load_config(a.config), a)
    assert r.existing_for("sadp", 0, "open_drawer") is None
    # The multi-task default entry is optional: no policies/default is shipped any more.
    entry = [e for e in plan.load_config(None)["existing"] if e["bundle"] == "policies/default"]
    assert entry and entry[0]["optional"] is True


def test_results_are_committed_and_old_ones_still_read(tmp_path):
    a = cli.parser().parse_args(["--work", str(tmp_path / "work")])
    r = runner.Runner(plan.load_config(None), a)
    assert r.results == ROOT / "docs" / "results", "the default result folder is in the repository"
    a = args(tmp_path, text=TINY_TASK)
    r = runner.Runner(plan.load_config(a.config), a)
    old = tmp_path / "work" / "results"
    old.mkdir(parents=True)
    (old / "data-train-open_drawer.json").write_text(json.dumps({"kind": "data", "dataset": "x"}))
    assert r.done("data-train-open_drawer") and r.result("data-train-open_drawer")["dataset"] == "x"
    assert r.result_path("data-heldout-open_drawer") == tmp_path / "results" / "data-heldout-open_drawer.json"
    # Paths under the repository are stored relative to it, and read back relative to it.
    assert runner.portable(ROOT / "policies" / "x") == "policies/x"
    assert runner.portable(tmp_path) == str(tmp_path)
    assert runner.resolve("policies/x") == ROOT / "policies" / "x"
    with pytest.raises(runner.UnitFailed, match="is not on this machine"):
        r.dataset_of("train-open_drawer")


def test_train_wall_time_adds_up_over_invocations(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    assert runner.add_train_wall(run, 10.0) == {"seconds": 10.0, "invocations": 1}
    assert runner.add_train_wall(run, 5.04) == {"seconds": 15.0, "invocations": 2}
    assert runner.read_gate(tmp_path / "none.json") is None


def write_result(folder: Path, uid: str, kind: str, **data) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{uid}.json").write_text(json.dumps({"unit": uid, "kind": kind, "commands": ["cmd " + uid],
                                                    "wall_s": 12.0, **data}))


def sweep() -> list[dict]:
    return [{"tau": t / 100, "f1": 50.0 + t / 10, "missed": 50.0 - t / 10} for t in range(1, 100)]


def metric_row(f1: float, missed: float) -> dict:
    return {**{k: 50.0 for k in plan_metric_keys()}, "f1": f1, "missed": missed, "episodes": 2, "sweep": sweep()}


def plan_metric_keys():
    from sadp_experiments.paper import METRIC_KEYS

    return METRIC_KEYS


def evald(task: str, rate: float) -> dict:
    return {"eval": {"tasks": [{"task": task, "seeds": [{"successes": 1, "episodes": 2, "rate": rate}]}]}}


def test_render_per_task_shows_gate_wall_success_and_continuation(tmp_path):
    a = args(tmp_path, text=TINY_TASK)
    cfg = plan.load_config(a.config)
    res = tmp_path / "results"
    for task, (sp, so, to, wall) in {"open_drawer": (50.0, 100.0, 0.0, 600.0),
                                     "close_drawer": (100.0, 100.0, 50.0, 1200.0)}.items():
        write_result(res, f"train-sadp-s0-{task}", "train", bundle=f"policies/{task}", existing=True, run="x",
                     provenance={"epochs": 100}, gate=GATE, train_wall_s=wall)
        write_result(res, f"eval-sadp-s0-{task}-e1-n2", "eval", **evald(task, sp))
        write_result(res, f"eval-sadp_oracle-s0-{task}-e1-n2", "eval", **evald(task, so))
        write_result(res, f"eval-task_only-s0-{task}-e1-n2", "eval", **evald(task, to))
        write_result(res, f"metrics-sadp-s0-{task}-n2", "metrics",
                     metrics={"tasks": {task: metric_row(80.0 if task == "open_drawer" else 90.0, 10.0)}})
    render.render(runner.Runner(cfg, a), cfg, a.results_md, a.figures)
    md = a.results_md.read_text()
    assert "Protocol: **per task** (as the paper, §IV-A)" in md
    assert "### Per-task models at a glance" in md
    line = next(l for l in md.splitlines() if l.startswith("| OpenDrawer | 50.0 ("))
    cells = [c.strip() for c in line.strip("|").split("|")]
    # Task, SADP, oracle, task_only, F1, missed, gate (median, p90, >30 mm, gripper, BAcc, F1, best tau,
    # F1 at it), wall, models
    assert cells[4:15] == ["80.0", "10.0", "3.2", "11.5", "2.0", "97.0", "91.0", "80.0", "0.48", "95.0", "10.0 min"], cells
    assert cells[2].startswith("100.0 (") and cells[3].startswith("0.0 (")
    avg = next(l for l in md.splitlines() if l.startswith("| Average | 75.0 | 100.0 | 25.0 | 85.0 | 10.0 | 3.2 |"))
    assert "15.0 min (mean of 2)" in avg
    assert "Gate of every per-task model" in md and "| 0.2 | 3.2 | 11.5 |" in md
    # Table III from the per-task metrics units, averaged over the tasks; the tau sweep figure.
    assert "| **Ours (sim)** | OpenDrawer | 50.0 | 50.0 | 50.0 | 80.0 |" in md
    assert "| **Ours (sim)** | Average | 50.0 | 50.0 | 50.0 | 85.0 |" in md
    assert md.count("![tau sweep](") == 2 and (a.figures / "tau_sweep.png").read_bytes().startswith(b"\x89PNG")
    # Still missing: the other rows, grouped by model with their tasks.
    assert "- train task_only seed 0: open_drawer, close_drawer" in md
    assert "- continuation metrics + tau sweep of sadp seed 1: open_drawer, close_drawer" in md
    assert "- data: heldout set of each task: open_drawer, close_drawer\n" in md
    assert "- data: train set of each task: open_drawer, close_drawer, meat_off_grill\n" in md
