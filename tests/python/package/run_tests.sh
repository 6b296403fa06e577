#!/usr/bin/env bash
# The Python package's tests: build the wheel with maturin (release, reusing the cargo
# release build in $CARGO_TARGET_DIR), install it into a fresh venv, run pytest there.
#
#   bash tests/python/package/run_tests.sh [pytest args...]
#
# PYTHON: the interpreter that makes the venvs (python3). BIMANUS_BIN: the Rust binary the
# tests compare the Python command with (default $CARGO_TARGET_DIR/release/bimanus when it
# exists). Prints the wheel build, install and pytest times.
set -euo pipefail
cd "$(dirname "$0")/../../.."
repo=$PWD
target="${CARGO_TARGET_DIR:-$repo/target}"
python="${PYTHON:-python3}"
work="$target/python-package"
mkdir -p "$work"

# maturin itself, in a venv of its own that is kept between runs.
if [ ! -x "$work/build-venv/bin/maturin" ]; then
  "$python" -m venv "$work/build-venv"
  "$work/build-venv/bin/pip" install --quiet --disable-pip-version-check "maturin>=1.5,<2"
fi

start=$SECONDS
rm -rf "$work/wheels"
(cd python && CARGO_TARGET_DIR="$target" "$work/build-venv/bin/maturin" build --release --quiet --out "$work/wheels")
wheel=$(ls "$work"/wheels/bimanus-*.whl)
echo "wheel built in $((SECONDS - start)) s: $(basename "$wheel") ($(du -h "$wheel" | cut -f1))"

start=$SECONDS
rm -rf "$work/venv"
"$python" -m venv "$work/venv"
"$work/venv/bin/pip" install --quiet --disable-pip-version-check "$wheel"
echo "wheel installed into a fresh venv in $((SECONDS - start)) s"
"$work/venv/bin/pip" install --quiet --disable-pip-version-check pytest "mujoco>=3.0" "pyarrow>=14" "pandas>=2.0"

if [ -z "${BIMANUS_BIN:-}" ] && [ -x "$target/release/bimanus" ]; then
  export BIMANUS_BIN="$target/release/bimanus"
fi
start=$SECONDS
# Run from outside the repository, so that `import bimanus` can only find the installed wheel.
cd "$work"
status=0
"$work/venv/bin/python" -m pytest -p no:cacheprovider -q "$repo/tests/python/package" "$@" || status=$?
echo "pytest took $((SECONDS - start)) s"
exit $status
