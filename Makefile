# sadp: one command sets up a fresh machine, one runs the workstation, one runs every test.
#   make setup   idempotent: Debian packages, the Python venv, the exported text encoder
#   make run     sadp-tui on its embedded defaults (simulator, built-in planner, shipped policy)
#   make test    the whole suite, Rust and Python
#   make install the binaries into $(PREFIX)/bin, the assets into $(PREFIX)/share/sadp
#   make lock    refresh constraints.txt, the lock of the Python environment (scripts/lock-python.sh)

SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
# The interpreter that makes the venv, and the CPython versions the lock (constraints.txt) installs
# on: onnxruntime 1.31, numpy 2.4 and torch 2.16 need >= 3.11; ur-rtde 1.6.5 has no wheel after 3.12.
PYTHON ?= python3
PY_SUPPORTED := 3.11 3.12
STAMPS := .venv/.stamps
APT_PACKAGES := pkg-config libudev-dev tmux libusb-1.0-0
# libonnxruntime: sadp-tui and sadp-policy find it in .venv themselves, whatever its python3.x
# (sadp_policy::venv_dylib); ORT_DYLIB_PATH, when the caller sets it, wins.
export PATH := $(CURDIR)/$(VENV)/bin:$(PATH)
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1
TEXT_ENCODER := models/text-encoder

.PHONY: default-policy task-policies experiments setup apt venv venv-lerobot lock text-encoder run test test-rust test-python bench bench-policy bench-fsync fuzz soak fmt clippy install

setup: apt venv venv-lerobot text-encoder

apt:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then echo "installing Debian packages:$$missing"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing) || \
	  (sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing); fi

venv: $(STAMPS)/venv

# Every package at the version of constraints.txt (pip freeze of the venv the tests passed on).
$(STAMPS)/venv: requirements.txt constraints.txt $(wildcard train/pyproject.toml) scripts/pyproject.toml
	@py=$(PY); test -x $$py || py=$(PYTHON); \
	v=$$($$py -c 'import sys; print("%d.%d" % sys.version_info[:2])') || exit 1; \
	case " $(PY_SUPPORTED) " in *" $$v "*) ;; *) echo "make setup: $$py is Python $$v; the pinned environment (constraints.txt) supports CPython $(PY_SUPPORTED): make setup PYTHON=python3.11 (remove $(VENV) first if it was made with $$v)" >&2; exit 1;; esac
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -r requirements.txt -c constraints.txt
	@if [ -f train/pyproject.toml ]; then $(PY) -m pip install -q -c constraints.txt -e train; fi
	$(PY) -m pip install -q -c constraints.txt -e scripts
	@mkdir -p $(STAMPS) && touch $@

# LeRobot's dataset API (lerobot-dataset 0.4.4, for `sadp-tui export --lerobot` and `sadp-tui
# import lerobot`) in a venv of its own: its pins (huggingface-hub < 0.36, datasets < 4.2) conflict
# with the main venv's. Every package at its lerobot/constraints.txt version, installed without
# resolving; torch's CUDA libraries are the main venv's, linked (lerobot/constraints.txt says why;
# where the main venv has none, torch must import without them, which the last line checks).
LEROBOT_VENV := .venv-lerobot
LEROBOT_PY := $(LEROBOT_VENV)/bin/python
venv-lerobot: $(LEROBOT_VENV)/.stamp

$(LEROBOT_VENV)/.stamp: lerobot/constraints.txt lerobot/pyproject.toml $(STAMPS)/venv
	@py=$(LEROBOT_PY); test -x $$py || py=$(PYTHON); \
	v=$$($$py -c 'import sys; print("%d.%d" % sys.version_info[:2])') || exit 1; \
	case " $(PY_SUPPORTED) " in *" $$v "*) ;; *) echo "make setup: $$py is Python $$v; the LeRobot venv (lerobot/constraints.txt) supports CPython $(PY_SUPPORTED): make setup PYTHON=python3.11 (remove $(LEROBOT_VENV) first if it was made with $$v)" >&2; exit 1;; esac
	@test -x $(LEROBOT_PY) || $(PYTHON) -m venv $(LEROBOT_VENV)
	$(LEROBOT_PY) -m pip install -q --no-deps -r lerobot/constraints.txt
	$(LEROBOT_PY) -m pip install -q --no-deps --no-build-isolation -e lerobot
	@sp=$$($(LEROBOT_PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])'); \
	main=$$($(PY) -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/nvidia; \
	if test -d $$main; then ln -sfn "$$(realpath --relative-to=$$sp $$main)" $$sp/nvidia; fi
	$(LEROBOT_PY) -c 'import ledataset.datasets.lerobot_dataset, sadp_lerobot.cli'
	@touch $@

# Refresh constraints.txt: the newest versions requirements.txt allows, installed into the venv
# and frozen (then `make test`, and commit constraints.txt).
lock:
	PYTHON=$(PYTHON) scripts/lock-python.sh $(VENV)
	@mkdir -p $(STAMPS) && touch $(STAMPS)/venv

text-encoder: $(TEXT_ENCODER)/encoder.json

$(TEXT_ENCODER)/encoder.json: $(STAMPS)/venv $(wildcard train/sadp_train/text_encoder.py)
	@if [ -f train/pyproject.toml ]; then $(PY) -m sadp_train export-text-encoder --out $(TEXT_ENCODER); \
	else echo "text encoder: train/ not present yet, skipped"; fi

run: setup
	cargo run --release -p sadp-tui --

test: setup test-rust test-python

# sadp-tui and sadp-ursim into $(PREFIX)/bin (cargo install), then the shipped assets into
# $(PREFIX)/share/sadp, where the installed sadp-tui looks beside itself: policies/ and
# models/text-encoder copied, .venv linked to this checkout's (sidecars, trainer, libonnxruntime).
PREFIX ?= $(HOME)/.local
install: setup
	cargo install --locked --path app --root $(PREFIX)
	cargo install --locked --path robot/ursim --root $(PREFIX)
	$(PREFIX)/bin/sadp-tui setup --from $(CURDIR) --to $(PREFIX)/share/sadp --force

# The tests build nothing themselves: `cargo test --workspace` builds every binary, test and
# example once, and the end-to-end and Python tests run them from SADP_TEST_BINS.
TEST_BINS := $(or $(CARGO_TARGET_DIR),$(CURDIR)/target)/debug

test-rust:
	cargo test --workspace --no-run
	SADP_TEST_BINS=$(TEST_BINS) cargo test --workspace --no-fail-fast

PY_TEST_DIRS = $(wildcard train/tests tests/python)

test-python:
	cargo test --workspace --no-run
	@if [ -n "$(PY_TEST_DIRS)" ]; then SADP_TEST_BINS=$(TEST_BINS) $(PY) -m pytest -q $(PY_TEST_DIRS); else echo "no Python tests yet"; fi

bench:
	cargo bench --workspace

# Policy runtime latency (Rust ORT vs PyTorch eager vs onnxruntime-Python, same weights) and heap
# growth over 10,000 steps; a default-size bundle is built with the trainer's pipeline first.
POLICY_BENCH_SOURCE ?= policies/close_drawer
# One run on one set of weights (POLICY_BENCH_SOURCE re-exported by the current exporter into a
# temporary folder; policies/ is not written):
# Rust, onnxruntime-Python and PyTorch eager steps, the bytes/FLOPs floor and the ratios (name=value).
bench-policy: venv
	$(PY) policy/scripts/bench_policy.py --source $(POLICY_BENCH_SOURCE) --threads 1

# The parsers' fuzz targets, a million cases each (outside `make test`, which runs 256 of each);
# counts and times: docs/RELIABILITY.md (RTDE: robot/ur5e/tests/protocol_fuzz.rs, 4000 in `make test`).
FUZZ_CASES ?= 1000000
fuzz:
	PROPTEST_CASES=$(FUZZ_CASES) cargo test --workspace --test episode_fuzz --test manifest_fuzz --test plan_fuzz --test protocol_fuzz -- --nocapture
	PROPTEST_CASES=$(FUZZ_CASES) cargo test --workspace --bins script_fuzz -- --nocapture

# The SIGKILL soak (outside `make test`): SOAK_KILLS headless rollouts on one sadp-ursim, each
# killed with SIGKILL at a random time; stop latency from the emulator's state, frames lost
# against the killed run's durable count; figures (name=value): docs/RELIABILITY.md.
SOAK_KILLS ?= 100
soak:
	cargo test --workspace --no-run
	SADP_TEST_BINS=$(TEST_BINS) SADP_SOAK_KILLS=$(SOAK_KILLS) cargo test --workspace --test sigkill_soak -- --ignored --nocapture

# The episode writer with and without its per-chunk fsync (steps/s, MB/s, p99 step write);
# figures: docs/PERFORMANCE.md. Dev profile (dependencies at opt-level 3), like the tests.
bench-fsync:
	cargo bench --workspace --bench episode_fsync --profile dev

fmt:
	cargo fmt --all

clippy:
	cargo clippy --workspace --all-targets -- -D warnings

# The shipped per-task bundles (policies/<task>): 40 demonstrations of the task, the 2-core recipe,
# resumable; work folder outside the repository (SADP_TASK_WORK).
#   make task-policies [TASKS="open_drawer close_drawer"] [SADP_TASK_EPOCHS=40]
task-policies: setup
	scripts/task-policies.sh $(TASKS)

# The multi-task policy (policies/default, no longer shipped; the fallback for a task without a
# bundle of its own): 30 demonstrations per scene, export, `sadp` training (hours on CPU).
#   make default-policy [EPOCHS=100] [MAX_STEPS=N]
default-policy: setup
	scripts/default-policy.sh $(EPOCHS) $(MAX_STEPS)

# The paper's experiments on our simulator: resumable (each unit's JSON under target/experiments/
# is skipped once written), with progress; renders docs/RESULTS.md and docs/figures/*.png.
#   make experiments [EXPERIMENTS_ARGS="--only sadp,task_only --seeds 0 --budget 3"]
experiments: setup
	cargo build --release -p sadp-tui
	$(VENV)/bin/sadp-experiments $(EXPERIMENTS_ARGS)
