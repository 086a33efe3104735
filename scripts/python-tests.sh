#!/usr/bin/env bash
# Build the Python extension and run the Python test suite.
#
#   scripts/python-tests.sh            # creates .venv if missing; needs PyPI for maturin, numpy, pytest, mypy,
#                                      # and the optional extras the tests exercise (pandas, matplotlib, ...);
#                                      # tries apt-get for a headless Chromium (the browser test skips without one)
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

echo "== a headless Chromium for the browser test (tests/test_browser.py skips, saying so, without one)"
# Tried, never required: apt-get as root or through passwordless sudo; WSNAV_NO_APT=1 skips it.
have_chromium() { command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || command -v google-chrome >/dev/null 2>&1; }
if [ -n "${WSNAV_CHROMIUM:-}" ] || have_chromium; then
    echo "   found"
elif [ "${WSNAV_NO_APT:-}" = 1 ]; then
    echo "   none, and WSNAV_NO_APT=1: not installing"
elif ! command -v apt-get >/dev/null 2>&1; then
    echo "   none, and no apt-get here: the browser test will skip"
else
    sudo=""
    if [ "$(id -u)" != 0 ]; then
        if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then sudo="sudo -n"; else sudo="none"; fi
    fi
    if [ "$sudo" = none ]; then
        echo "   none, and apt-get needs root (no passwordless sudo): the browser test will skip"
    else
        apt_install() { $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1; }
        if apt_install || { $sudo apt-get update -qq >/dev/null 2>&1 && apt_install; }; then
            echo "   installed chromium with apt-get"
        else
            echo "   apt-get could not install chromium: the browser test will skip"
        fi
    fi
fi

echo "== pytest"
"$py" -m pytest -q
