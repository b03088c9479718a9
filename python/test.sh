#!/usr/bin/env bash
# The Python tests: builds the extension into a virtual environment (maturin develop, reusing
# the cargo target folder) and runs the pytest suite. Arguments go to pytest; the default runs
# every test but the `ml` tier (torch-based peers); `python/test.sh -m ml` runs that tier, after
# installing requirements-ml.txt into its own environment.
#   VIRL_VENV   the virtual environment (default $HOME/.cache/virl-venv, or virl-venv-ml for -m ml)
set -euo pipefail
cd "$(dirname "$0")"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$(cd .. && pwd)/target}"
requirements=requirements-test.txt
venv="${VIRL_VENV:-$HOME/.cache/virl-venv}"
args=("$@")
if [ ${#args[@]} -eq 0 ]; then
  args=(-m "not ml")
elif [[ " ${args[*]} " == *" -m ml "* ]]; then
  requirements=requirements-ml.txt
  venv="${VIRL_VENV:-$HOME/.cache/virl-venv-ml}"
fi
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check -r "$requirements"
if [ "$requirements" = requirements-ml.txt ]; then
  "$venv/bin/pip" install -q --disable-pip-version-check --no-deps -r requirements-ml-nodeps.txt
fi
# The command line the Python-equals-Rust tests compare with, built as the test command builds
# it (the same packages and features, so nothing is rebuilt after `cargo test --workspace`).
cargo test --workspace --locked --no-run -q 2>/dev/null || cargo test --workspace --locked --no-run
export VIRL_BIN="$CARGO_TARGET_DIR/debug/virl"
VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" "$venv/bin/maturin" develop --locked -q
"$venv/bin/python" -m pytest -q tests "${args[@]}"
