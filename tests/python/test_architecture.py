"""The architecture rules of docs/ARCHITECTURE.md hold: `scripts/check_architecture.py` reads the
crate graph from `cargo metadata` and each crate's module graph from its sources, and reports no
forbidden crate dependency, no app/src file over 600 lines and no module cycle. Its checks are
themselves tested on small fixtures, so a checker that finds nothing cannot pass unnoticed."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))

import check_architecture as ca  # noqa: E402


def test_the_workspace_follows_its_map():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "check_architecture.py")],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def _crate(tmp_path, files):
    for name, text in files.items():
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return ca.Crate("fixture", tmp_path / "lib.rs")


def test_a_sibling_cycle_is_found_and_a_reexport_is_not_one(tmp_path):
    crate = _crate(tmp_path, {
        "lib.rs": "mod a;\nmod b;\nmod c;\npub use c::Thing;\n#[cfg(test)]\nmod tests;\n",
        "a.rs": "use crate::b::go;\npub(crate) fn run() { go() }\n",
        "b.rs": "pub(crate) fn go() { crate::a::run() }\n",
        # c names an item its parent re-exports from c itself: no edge anywhere.
        "c.rs": "pub struct Thing;\npub fn make() -> super::Thing { Thing }\n",
        "tests.rs": "use super::*;\nuse crate::a::run;\n",
    })
    cycles = ca.find_cycles(crate.edges())
    assert [sorted(c) for c in cycles] == [[("a",), ("b",)]]


def test_nested_use_trees_expand():
    assert ca.expand_use("crate::{a::{X, Y}, b::Z as W, c::*}") == [
        "crate::a::X", "crate::a::Y", "crate::b::Z", "crate::c"]


def test_a_forbidden_crate_dependency_is_reported():
    meta = {"packages": [
        {"name": "sadp-planner", "manifest_path": str(ROOT / "planner/Cargo.toml"),
         "dependencies": [{"name": "sadp-sim", "kind": None}, {"name": "sadp-core", "kind": None}],
         "targets": []},
        {"name": "sadp-sim", "manifest_path": str(ROOT / "robot/sim/Cargo.toml"),
         "dependencies": [], "targets": []},
    ]}
    problems = ca.crate_rules(meta)
    assert "sadp-planner depends on sadp-sim, which its row does not allow" in problems
    assert any(p.startswith("only 1 crates under robot/") for p in problems)


def test_panes_reaching_a_plotting_crate_are_reported():
    def pkg(name, *deps, dev=()):
        return {"name": name, "dependencies": [{"name": d, "kind": None} for d in deps]
                + [{"name": d, "kind": "dev"} for d in dev]}
    meta = {"packages": [pkg("sadp-panes", "sadp-core", "sadp-annotate", "ratatui"),
                         pkg("sadp-annotate", "sadp-core", "plotters"), pkg("sadp-core", "serde", dev=("image",))]}
    assert ca.pure_rendering(meta) == ["sadp-panes depends on plotters (through sadp-annotate): panes are pure rendering, no plotting crate"]
    meta["packages"][0] = pkg("sadp-panes", "sadp-core", "ratatui")
    assert ca.pure_rendering(meta) == []


def test_a_backend_opened_outside_the_robot_factory_is_reported(tmp_path):
    src = tmp_path / "app" / "src"
    (src / "cmd").mkdir(parents=True)
    (src / "robots.rs").write_text(
        "pub fn sim() -> SimRobot { SimRobot::new(SimConfig::default()) }\n"
        "pub fn limited<R>(r: R) -> Limited<R> { Limited::new(r, Limits::default()) }\n")
    (src / "cmd" / "eval.rs").write_text(
        "// SimRobot::new( in a comment is not a call\n"
        "fn open() -> Box<dyn Robot> { Box::new(SimRobot::new(SimConfig::default())) }\n"
        "#[cfg(test)]\nmod tests {\n    fn t() { let _ = Limited::new(x, y); }\n}\n")
    problems = ca.robot_factory(tmp_path)
    assert problems == ["app/src/cmd/eval.rs: calls SimRobot::new( outside the one robot factory "
                        "(app/src/robots.rs)"], problems


def test_a_test_that_runs_cargo_is_reported(tmp_path):
    (tmp_path / "tests" / "python").mkdir(parents=True)
    (tmp_path / "tests" / "python" / "test_x.py").write_text(
        'import shutil, subprocess\nsubprocess.run([shutil.which("cargo"), "build"])\n')
    (tmp_path / "tests" / "python" / "test_ok.py").write_text("import os\n")
    assert ca.no_cargo_in_tests(tmp_path) == [
        "tests/python/test_x.py: runs cargo (tests take the built binaries from SADP_TEST_BINS)"]
