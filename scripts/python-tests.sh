#!/usr/bin/env bash
# Build the Python extension and run the Python test suite.
#
#   scripts/python-tests.sh            # creates .venv if missing; needs PyPI for maturin, numpy, pytest, mypy,
#                                      # and the optional extras the tests exercise (pandas, matplotlib, ...)
#
# The extension is built with `maturin develop --release` into the shared cargo target dir
# (CARGO_TARGET_DIR, default target/), so CI compiles the workspace once. Stubs are checked with
# `python -m mypy.stubtest wsnav._wsnav` against the compiled (abi3) module, and the package
# sources with mypy. Exits non-zero on the first failure.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
venv="${WSNAV_VENV:-$root/.venv}"
python="${PYTHON:-python3}"

if [ ! -x "$venv/bin/python" ]; then
    echo "== creating $venv"
    "$python" -m venv "$venv"
fi
py="$venv/bin/python"

echo "== installing build and test tools"
"$py" -m pip install --quiet --disable-pip-version-check --upgrade pip
"$py" -m pip install --quiet --disable-pip-version-check "maturin>=1.5,<2" numpy pytest mypy mcap-ros2-support pymap3d pyarrow "dask[distributed,dataframe]" pandas matplotlib

echo "== building wsnav._wsnav (maturin develop --release, target dir $CARGO_TARGET_DIR)"
# maturin develop installs into the environment named by VIRTUAL_ENV.
VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" "$venv/bin/maturin" develop --release --quiet

echo "== checking the stubs against the compiled module (mypy.stubtest)"
"$py" -m mypy.stubtest wsnav._wsnav
"$py" -m mypy python/wsnav

echo "== pytest"
"$py" -m pytest -q
