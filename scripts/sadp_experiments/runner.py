"""Running the units: each runs the real binaries, its output logged under WORK/logs/, and writes
its result as RESULTS/<unit>.json (default docs/results/, committed, so the experiments resume on
another machine; results left in the old place, WORK/results/, are still read); a unit whose JSON
exists is skipped. Paths inside the results are relative to the repository root where they lie
under it. Progress with tqdm."""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import os
import shlex
import signal
import subprocess
import time
from pathlib import Path

from . import ROOT
from .plan import Unit, per_task


class BudgetExceeded(Exception):
    """The time budget ran out; the runner stops and can be started again."""


class UnitFailed(Exception):
    """A unit's command failed; its log names the reason."""


class Runner:
    def __init__(self, cfg: dict, args: argparse.Namespace):
        self.cfg = cfg
        self.work = Path(args.work).resolve()
        results = getattr(args, "results", None)
        self.results = Path(results).resolve() if results else ROOT / "docs" / "results"
        # Before results were committed they lived in WORK/results: still read there.
        self.legacy_results = self.work / "results"
        self.logs = self.work / "logs"
        self.bin = Path(args.bin).resolve()
        self.sadp_train = Path(args.sadp_train).resolve()
        self.deadline = None if args.budget is None else time.monotonic() + args.budget * 3600.0
        self.quiet = args.quiet
        self.env = dict(os.environ)
        self.env.setdefault("HF_HUB_OFFLINE", "1")
        self.env.setdefault("TRANSFORMERS_OFFLINE", "1")
        for var in ("SADP_POLICY", "SADP_STORE", "SADP_ROBOT"):
            self.env.pop(var, None)

    # paths
    def result_path(self, uid: str) -> Path:
        """Where unit `uid`'s result is (the results folder, else the old WORK/results) or will be written."""
        p = self.results / f"{uid}.json"
        if not p.is_file():
            old = self.legacy_results / f"{uid}.json"
            if old.is_file():
                return old
        return p

    def done(self, uid: str) -> bool:
        return self.result_path(uid).is_file()

    def result(self, uid: str) -> dict | None:
        p = self.result_path(uid)
        return json.loads(p.read_text()) if p.is_file() else None

    def data_dir(self, name: str) -> Path:
        return self.work / "data" / name

    def dataset_of(self, name: str) -> Path:
        r = self.result(f"data-{name}")
        if r is None:
            raise UnitFailed(f"data set {name} not made yet")
        return self.here(r["dataset"], f"data-{name}")

    def here(self, p: str, uid: str) -> Path:
        """A path from a result file (relative: to the repository root), which must exist on this machine."""
        path = resolve(p)
        if not path.exists():
            raise UnitFailed(f"{path} (from the result of {uid}) is not on this machine: copy it here, or delete "
                             f"{rel_root(self.result_path(uid))} to make it again")
        return path

    def existing_for(self, variant: str, seed: int, task: str | None = None) -> dict | None:
        """The [[existing]] entry standing for (variant, seed) — per_task: for (variant, seed, task),
        an entry with that `task`; multi_task: an entry without `task`."""
        if per_task(self.cfg) and task is None:
            return None
        want = task if per_task(self.cfg) else None
        for e in self.cfg["existing"]:
            if e.get("variant") == variant and int(e.get("seed", 0)) == seed and e.get("task") == want:
                if e.get("optional") and not (ROOT / e["bundle"] / "policy.json").is_file():
                    return None
                return e
        return None

    # running commands
    def run(self, unit: Unit, argv: list[str], progress=None) -> None:
        """Runs argv, its output appended to WORK/logs/<unit>.log; stopped when the budget ends."""
        import threading

        self.logs.mkdir(parents=True, exist_ok=True)
        log = self.logs / f"{unit.id}.log"
        with open(log, "a") as f:
            f.write(f"$ {shlex.join(argv)}\n")
            f.flush()
            proc = subprocess.Popen(argv, cwd=ROOT, env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    text=True, bufsize=1, start_new_session=True)

            def pump() -> None:
                assert proc.stdout is not None
                for line in proc.stdout:
                    f.write(line)
                    if progress is not None:
                        progress(line)

            reader = threading.Thread(target=pump, daemon=True)
            reader.start()
            try:
                left = None if self.deadline is None else max(0.0, self.deadline - time.monotonic())
                rc = proc.wait(timeout=left)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait()
                reader.join()
                raise BudgetExceeded(f"budget reached during {unit.id}") from None
            except KeyboardInterrupt:
                os.killpg(proc.pid, signal.SIGTERM)
                proc.wait()
                raise
            reader.join()
        if rc != 0:
            tail = log.read_text().strip().splitlines()[-3:]
            raise UnitFailed(f"{shlex.join(argv[:3])}… exited with {rc}: {' | '.join(tail)} (log {log})")

    def write_result(self, unit: Unit, data: dict, commands: list[list[str]], started: float) -> None:
        self.results.mkdir(parents=True, exist_ok=True)
        out = {
            "unit": unit.id, "kind": unit.kind, "seed": unit.seed, "params": unit.params,
            "commands": [shlex.join(c) for c in commands], "wall_s": round(time.time() - started, 1),
            "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "git_revision": git_revision(), **data,
        }
        tmp = self.result_path(unit.id).with_suffix(".json.tmp")
        tmp.write_text(json.dumps(out, indent=1) + "\n")
        os.replace(tmp, self.result_path(unit.id))

    def tui(self, *args) -> list[str]:
        return [str(self.bin), *map(str, args)]

    # unit kinds
    def existing_dataset(self, unit: Unit) -> tuple[Path, str] | None:
        """An export to use as it is for a training-set unit: multi_task's `dataset`, per_task's
        <task_datasets_dir>/<task>/dataset; None when there is none (the runner makes one)."""
        p = unit.params
        if p.get("set") == "heldout" or p["name"] == "heldout":
            return None
        if p.get("task") and self.cfg["task_datasets_dir"]:
            rel_ds = Path(self.cfg["task_datasets_dir"]) / p["task"] / "dataset"
            src = f"existing export {rel_ds} (config `task_datasets_dir`)"
        elif p["name"] == "train" and self.cfg["dataset"]:
            rel_ds, src = Path(self.cfg["dataset"]), f"existing export {self.cfg['dataset']} (config `dataset`)"
        else:
            return None
        ds = (ROOT / rel_ds).resolve()
        return (ds, src) if (ds / "manifest.json").is_file() else None

    def do_data(self, unit: Unit) -> None:
        started, cmds = time.time(), []
        p = unit.params
        name, kind = p["name"], p.get("set", p["name"])
        d = self.data_dir(name)
        store = d / "store"
        found = self.existing_dataset(unit)
        if found is not None:
            ds, src = found
            self.write_result(unit, {"dataset": portable(ds), "manifest_sha256": sha256(ds / "manifest.json"),
                                     "source": src, **manifest_summary(ds)}, cmds, started)
            return
        if kind == "heldout":
            tasks, n, seed = ([p["task"]] if p.get("task") else self.cfg["tasks"]), self.cfg["heldout_demos"], self.cfg["heldout_seed"]
        elif kind == "lambda":
            tasks, n, seed = [self.cfg["lambda_task"]], self.cfg["train_demos"], self.cfg["train_seed"]
        elif p.get("task"):
            tasks, n, seed = [p["task"]], self.cfg["train_demos"], self.cfg["train_seed"]
        else:
            tasks, n, seed = self.cfg["train_tasks"], self.cfg["train_demos"], self.cfg["train_seed"]
        if store.exists():  # a half-made data set from an interrupted run: start it again
            import shutil

            shutil.rmtree(d)
        for task in tasks:
            c = self.tui("--store", store, "generate", "--task", task, "--episodes", n, "--seed", seed, "--quiet")
            self.run(unit, c)
            cmds.append(c)
        c = self.tui("--store", store, "review", "--accept-unreviewed", "--queue", "--author", "experiments")
        self.run(unit, c)
        cmds.append(c)
        data = {"store": portable(store), "tasks": tasks, "attempts_per_task": n, "first_seed": seed,
                "kept": count_episodes(store)}
        if kind != "heldout":
            ds = d / "dataset"
            c = self.tui("--store", store, "export", "--out", ds, "--encoder", ROOT / "models/text-encoder")
            self.run(unit, c)
            cmds.append(c)
            data.update({"dataset": portable(ds), "manifest_sha256": sha256(ds / "manifest.json"), **manifest_summary(ds)})
        self.write_result(unit, data, cmds, started)

    def do_train(self, unit: Unit, bar_factory) -> None:
        started, cmds = time.time(), []
        p = unit.params
        data_uid = f"data-{p['dataset']}"
        existing = self.existing_for(p["variant"], unit.seed, p.get("task")) if p.get("lambda_max") is None else None
        if existing is not None:
            bundle = (ROOT / existing["bundle"]).resolve()
            if not (bundle / "policy.json").is_file():
                what = f"{p['variant']} seed {unit.seed}" + (f" task {p['task']}" if p.get("task") else "")
                raise UnitFailed(f"config [[existing]] names {existing['bundle']} for {what}, "
                                 "but it holds no policy.json: ship it first, or remove the entry to train here")
            pj = json.loads((bundle / "policy.json").read_text())
            prov = pj.get("provenance", {})
            used = self.result(data_uid) or {}
            note = None
            if used.get("manifest_sha256") and prov.get("dataset_manifest_sha256") not in (None, used["manifest_sha256"]):
                note = (f"trained on a different export than {data_uid} "
                        f"(bundle: {prov.get('dataset_manifest_sha256')}, {data_uid}: {used['manifest_sha256']})")
            run = resolve(existing["run"]) if existing.get("run") else None
            gate = read_gate(bundle / "gate.json") or (read_gate(run / "gate.json") if run and run.is_dir() else None)
            if gate is None and prov.get("gate"):
                gate = {"final": prov["gate"], "source": "policy.json provenance"}
            elif (prov.get("gate") or {}).get("after") == "head_stage":
                # The head the bundle ships was gated after the fit's head-only stage: that row is
                # the bundle's (the fit's last row keeps the training time).
                gate = {**gate, "final": {**(gate.get("final") or {}), **prov["gate"]}, "source": "policy.json provenance (after the head stage)"}
            # Its training time: the entry's wall_s, else the trainer's own (the last gate row's
            # train_seconds: optimiser steps only, summed over resumes).
            wall = existing.get("wall_s")
            if wall is None:
                wall = ((gate or {}).get("final") or {}).get("train_seconds")
            self.write_result(unit, {"bundle": portable(bundle), "variant": pj.get("variant"), "existing": True,
                                     "run": existing.get("run"), "provenance": prov, "note": note, "gate": gate,
                                     "train_wall_s": wall}, cmds, started)
            return
        dataset = self.dataset_of(p["dataset"])
        run = self.work / "runs" / unit.id
        c = [str(self.sadp_train), "fit", str(dataset), "--variant", p["variant"], "--seed", str(unit.seed),
             "--out", str(run), "--progress", "jsonl", *self.fit_args()]
        if p.get("lambda_max") is not None:
            c += ["--lambda-max", str(p["lambda_max"])]
        if (run / "checkpoint.pt").is_file():
            c.append("--resume")
        bar = bar_factory(unit)
        last_gate: list[str] = []  # the newest gate's first-action error, shown beside the loss

        def progress(line: str) -> None:
            try:
                ev = json.loads(line)
            except ValueError:
                return
            if not isinstance(ev, dict) or bar is None:
                return
            if ev.get("event") == "start":
                bar.reset(total=int(ev.get("steps", 0)) or None)
            elif ev.get("event") == "step":
                bar.total = int(ev.get("total", bar.total or 0)) or bar.total
                bar.n = int(ev.get("step", 0))
                bar.set_postfix_str(f"loss={ev.get('loss_action', 0):.4f}" + "".join(last_gate), refresh=False)
                bar.refresh()
            elif ev.get("event") == "gate" and isinstance(ev.get("pos_err_mm_median"), (int, float)):
                last_gate[:] = [f", gate {ev['pos_err_mm_median']:.1f} mm"]

        t_fit = time.time()
        try:
            self.run(unit, c, progress)
        finally:
            if bar is not None:
                bar.close()
            wall = add_train_wall(run, time.time() - t_fit)  # every try counts, the interrupted ones too
        cmds.append(c)
        bundle = run / "bundle"
        if not (bundle / "policy.json").is_file():  # a step-limited run leaves a checkpoint only
            c = [str(self.sadp_train), "export", str(run / "checkpoint.pt"), "--out", str(bundle)]
            self.run(unit, c)
            cmds.append(c)
        pj = json.loads((bundle / "policy.json").read_text())
        self.write_result(unit, {"bundle": portable(bundle), "run": portable(run), "variant": pj.get("variant"),
                                 "existing": False, "provenance": pj.get("provenance", {}),
                                 "gate": read_gate(run / "gate.json"), "train_wall_s": wall["seconds"],
                                 "train_invocations": wall["invocations"]}, cmds, started)

    def fit_args(self) -> list[str]:
        """The arguments after --variant/--seed/--out/--progress of every `sadp-train fit`. per_task:
        `--epochs` when the config sets `epochs`, then `fit_args` (default none: the trainer's own
        defaults). multi_task: `fit_args`, or (match_existing) the training settings of the existing
        multi-task sadp bundle."""
        if per_task(self.cfg):
            epochs = [] if self.cfg["epochs"] is None else ["--epochs", str(self.cfg["epochs"])]
            return epochs + [str(a) for a in self.cfg["fit_args"]]
        e = self.existing_for("sadp", 0)
        pj_path = (ROOT / e["bundle"] / "policy.json") if e else None
        if not (self.cfg["match_existing"] and pj_path is not None and pj_path.is_file()):
            return [str(a) for a in self.cfg["fit_args"]]
        pj = json.loads(pj_path.read_text())
        prov, net = pj.get("provenance", {}), pj.get("network", {})
        args = []
        for key, flag in (("epochs", "--epochs"), ("lr", "--lr"), ("batch_size", "--batch-size"),
                          ("steps", "--max-steps")):
            if prov.get(key) is not None:
                args += [flag, str(prov[key])]
        if net.get("down_dims"):
            args += ["--down-dims", *map(str, net["down_dims"])]
        if prov.get("bf16"):
            args.append("--bf16")
        return args + ["--checkpoint-every", "100"]

    def bundle_of(self, train_uid: str) -> Path:
        r = self.result(train_uid)
        if r is None:
            raise UnitFailed(f"{train_uid} has no result yet")
        return self.here(r["bundle"], train_uid)

    def do_eval(self, unit: Unit) -> None:
        started = time.time()
        p = unit.params
        raw = self.work / "raw" / f"{unit.id}.json"
        c = self.tui("eval", "--task", p["task"], "--episodes", p["episodes"], "--seeds", p["eval_seed"],
                     "--policy", self.bundle_of(p["train"]), "--switch", p["switch"], "--max-steps",
                     self.cfg["max_steps"], "--model", p["row"], "--out", self.work / "reports" / unit.id,
                     "--json", raw)
        self.run(unit, c)
        self.write_result(unit, {"eval": json.loads(raw.read_text())}, [c], started)

    def do_metrics(self, unit: Unit) -> None:
        started = time.time()
        p = unit.params
        held_uid = p.get("heldout", "data-heldout")
        held = self.result(held_uid)
        raw = self.work / "raw" / f"{unit.id}.json"
        only = ["--task", p["task"]] if p.get("task") else []
        c = self.tui("--store", self.here(held["store"], held_uid), "metrics", *only, "--predict",
                     self.bundle_of(p["train"]), "--tau", self.cfg["tau"], "--out", self.work / "reports" / unit.id,
                     "--timelines", 2, "--json", raw)
        self.run(unit, c)
        self.write_result(unit, {"metrics": json.loads(raw.read_text())}, [c], started)

    def execute(self, units: list[Unit]) -> int:
        from tqdm import tqdm

        todo = [u for u in units if not self.done(u.id)]
        skipped = len(units) - len(todo)
        print(f"experiments: {len(units)} units in scope, {skipped} done already, {len(todo)} to run "
              f"(results in {self.results})", flush=True)
        failed: list[str] = []
        bar = tqdm(todo, unit="unit", dynamic_ncols=True, disable=self.quiet or not todo)

        def train_bar(unit: Unit):
            if self.quiet:
                return None
            return tqdm(total=None, desc=f"  {unit.id}", unit="step", position=1, leave=False, dynamic_ncols=True)

        for u in bar:
            bar.set_description(u.id)
            if any(not self.done(d) for d in u.deps):
                missing = [d for d in u.deps if not self.done(d)]
                failed.append(f"{u.id}: skipped, needs {', '.join(missing)}")
                continue
            if self.deadline is not None and time.monotonic() > self.deadline:
                bar.close()
                print("experiments: the time budget is spent; run again to continue", flush=True)
                return 2
            t0 = time.time()
            try:
                if u.kind == "data":
                    self.do_data(u)
                elif u.kind == "train":
                    self.do_train(u, train_bar)
                elif u.kind == "eval":
                    self.do_eval(u)
                else:
                    self.do_metrics(u)
            except BudgetExceeded as e:
                bar.close()
                print(f"experiments: {e}; run again to continue (training resumes from its checkpoint)", flush=True)
                return 2
            except UnitFailed as e:
                failed.append(f"{u.id}: {e}")
                tqdm.write(f"FAILED {u.id}: {e}")
                continue
            tqdm.write(f"done {u.id} in {fmt_s(time.time() - t0)}: {summary(self.result(u.id))}")
        bar.close()
        if failed:
            print(f"experiments: {len(failed)} unit(s) did not finish:", flush=True)
            for f in failed:
                print(f"  {f}")
            return 1
        return 0


# ───────────────────────────── helpers ─────────────────────────────


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def manifest_summary(ds: Path) -> dict:
    m = json.loads((ds / "manifest.json").read_text())
    eps = m.get("episodes", [])
    tasks: dict[str, int] = {}
    for e in eps:
        tasks[e.get("task", "?")] = tasks.get(e.get("task", "?"), 0) + 1
    return {"n_episodes": len(eps), "n_frames": m.get("n_frames"), "episodes_per_task": tasks,
            "text_encoder": m.get("text_encoder")}


def count_episodes(store: Path) -> dict:
    import sqlite3

    con = sqlite3.connect(store / "store.sqlite")
    try:
        rows = con.execute("SELECT meta_json FROM episodes").fetchall()
    except sqlite3.Error:
        return {}
    finally:
        con.close()
    out: dict[str, int] = {}
    for (meta,) in rows:
        try:
            scene = json.loads(meta).get("scene", "?")
        except (ValueError, TypeError):
            scene = "?"
        out[scene] = out.get(scene, 0) + 1
    return out


def portable(p: Path) -> str:
    """A path for a result file: relative to the repository root when under it (so the committed
    results hold no machine's absolute paths), else absolute."""
    p = Path(p).resolve()
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def resolve(p: str | Path) -> Path:
    """A path from a result file or the config: relative ones are relative to the repository root."""
    p = Path(p)
    return p if p.is_absolute() else ROOT / p


def rel_root(p: Path) -> str:
    return portable(p)


def read_gate(path: Path) -> dict | None:
    """The trainer's gate.json (open-loop first-action error and continuation scores on held-out
    episodes, every checkpoint and the end), or None when the run has none."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


TRAIN_WALL = "experiments-train-wall.json"


def add_train_wall(run: Path, seconds: float) -> dict:
    """Adds one `sadp-train fit` invocation's wall time to RUN/experiments-train-wall.json, so a
    training resumed over several sessions reports its whole time."""
    path = Path(run) / TRAIN_WALL
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        doc = {"seconds": 0.0, "invocations": 0}
    doc = {"seconds": round(float(doc.get("seconds", 0.0)) + seconds, 1), "invocations": int(doc.get("invocations", 0)) + 1}
    if Path(run).is_dir():
        path.write_text(json.dumps(doc) + "\n")
    return doc


def git_revision() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def fmt_s(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def summary(r: dict | None) -> str:
    if r is None:
        return "no result"
    if r["kind"] == "eval":
        t = r["eval"]["tasks"][0]
        s = t["seeds"][0]
        return f"{t['task']} {s['successes']}/{s['episodes']} ({s['rate']:.1f} %)"
    if r["kind"] == "metrics":
        return ", ".join(f"{k} F1 {v['f1']:.1f}" for k, v in r["metrics"]["tasks"].items())
    if r["kind"] == "train":
        final = (r.get("gate") or {}).get("final") or {}
        gate = f", gate {final['pos_err_mm_median']:.1f} mm median" if final.get("pos_err_mm_median") is not None else ""
        return f"bundle {r['bundle']}" + (" (existing)" if r.get("existing") else "") + gate
    return r.get("dataset") or r.get("store", "")

