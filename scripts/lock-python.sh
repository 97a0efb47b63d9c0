#!/usr/bin/env bash
# Refreshes constraints.txt, the lock of the Python environment `make setup` installs
# (`pip install -r requirements.txt -c constraints.txt`): the newest versions requirements.txt
# allows are installed into the venv (dependencies too), then the venv is frozen with a header
# naming the date, the interpreter and the platform. `make lock` runs it; run `make test` after,
# and commit constraints.txt with the change that needed it.
#
# Usage: scripts/lock-python.sh [VENV]      (default .venv, made with $PYTHON or python3 if missing)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:-.venv}
py=$venv/bin/python
if [ ! -x "$py" ]; then
  "${PYTHON:-python3}" -m venv "$venv"
fi
"$py" -m pip install -q --upgrade --upgrade-strategy eager -r requirements.txt
if [ -f train/pyproject.toml ]; then "$py" -m pip install -q -e train; fi
"$py" -m pip install -q -e scripts
frozen=$("$py" -m pip freeze --exclude-editable)
interp=$("$py" -c 'import platform, sys; print(f"{platform.python_implementation()} {platform.python_version()}, {sys.platform} {platform.machine()}")')
tmp=$(mktemp constraints.txt.XXXXXX)
trap 'rm -f "$tmp"' EXIT
{
  cat <<EOF
# constraints.txt: the Python environment \`make setup\` installs, version for version
# (\`pip install -r requirements.txt -c constraints.txt\`). requirements.txt names what the project
# uses and pins what a contract depends on; this file pins every package, dependencies included, so
# a fresh machine gets the venv the tests passed on (torch's ONNX exporter, onnxruntime, numpy,
# transformers, ...). A constraint only limits a version: packages a platform does not install
# (the nvidia-* CUDA wheels, triton) are ignored there.
#
# Frozen from $venv with \`pip freeze --exclude-editable\` on $(date -u +%F), $interp.
# Python versions: the Makefile's PY_SUPPORTED (checked by \`make setup\`).
# Refresh: \`make lock\` (scripts/lock-python.sh), then \`make test\`, and commit this file with the
# change that needed it. tests/python/test_python_lock.py checks the venv against it.
EOF
  printf '%s\n' "$frozen"
} >"$tmp"
mv "$tmp" constraints.txt
trap - EXIT
echo "constraints.txt: $(printf '%s\n' "$frozen" | grep -c '==') packages pinned ($interp)"
