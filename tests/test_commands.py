"""Every command the README and docs/ show (their ```sh blocks) runs as written.

Each file's blocks run in order with bash (``set -euo pipefail``) in one scratch folder that
sees the repository's ``tests/`` (the RAV4 files), with ``wsnav-cli`` on ``PATH`` (the release
build the other tests use). ``cargo run --release --bin wsnav-cli -- ARGS`` runs that build too,
and ``cargo run --release -p wsnav-sim --example results -- ARGS`` the example cargo test built;
the commands that install or rebuild, or run for minutes, are not run, and the test checks that
they are exactly the ones listed in ``NOT_RUN`` (with why), so a new command in the docs is either
run or listed here. The Python blocks are ``tests/test_docs.py``'s, the README's Rust block is a
doc test of ``wsnav-sim``.
"""

from __future__ import annotations

import os
import pathlib
import re
import subprocess

import pytest

from conftest import ROOT

#: Commands that are not run, by how they start, and why.
NOT_RUN = {
    "./scripts/test.sh": "the whole test suite, which this test is part of",
    "cargo install --path crates/wsnav-cli": "installs into ~/.cargo/bin and compiles the CLI again (minutes); the path is checked",
    'pip install': "installs into the environment; scripts/python-tests.sh builds the same package",
    "cargo run --release -p wsnav-sim --example fusion": "200 random drives: minutes (docs/fused.md gives its numbers)",
    "cargo run --release -p wsnav-sim --example distribution": "100 random drives: minutes (docs/results.md gives its numbers)",
    "rustup target add": "installs a compiler target (network)",
    "apt-get install": "installs Debian packages (root, network)",
    "scripts/embedded.sh": "the firmware under QEMU, 2-3 minutes: scripts/test.sh runs it",
    "qemu-system-arm": "scripts/embedded.sh runs the firmware in QEMU and checks it",
    "cargo build --release --manifest-path examples/firmware/Cargo.toml": "the firmware build: scripts/embedded.sh does it",
    "cargo run --release --manifest-path examples/firmware/Cargo.toml": "the firmware's host run: scripts/embedded.sh does it",
    "cargo build --release -p wsnav-serve": "cargo test builds it",
    "target/release/wsnav-serve": "a long-running service that needs a broker: its tests and scripts/service-test.sh start one",
}

SHIMS = r"""
set -euo pipefail
not_run() { printf '%s\n' "$*" >> "$WSNAV_NOT_RUN"; }
cargo() {
    case "$*" in
        "run --release --bin wsnav-cli -- "*) shift 5; wsnav-cli "$@" ;;
        "run --release -p wsnav-sim --example results -- "*)
            shift 7
            if [ -x "$WSNAV_TARGET/release/examples/results" ]; then "$WSNAV_TARGET/release/examples/results" "$@"
            else not_run "cargo run --release -p wsnav-sim --example results (not built)"; fi ;;
        *) not_run "cargo $*" ;;
    esac
}
pip() { not_run "pip $*"; }
"""

DOCS = ["README.md", *sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md"))]


def _blocks(name: str) -> list:
    text = (ROOT / name).read_text(encoding="utf-8")
    return re.findall(r"^```(?:sh|bash)\n(.*?)^```", text, flags=re.S | re.M)


@pytest.mark.parametrize("name", [d for d in DOCS if _blocks(d)])
def test_the_commands_of_each_page_run(name: str, cli: pathlib.Path, tmp_path: pathlib.Path) -> None:
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "wsnav-cli").symlink_to(cli)
    work = tmp_path / "work"
    work.mkdir()
    (work / "tests").symlink_to(ROOT / "tests")
    not_run = tmp_path / "not_run.txt"
    not_run.touch()
    env = {
        **os.environ,
        "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
        "WSNAV_NOT_RUN": str(not_run),
        "WSNAV_TARGET": str(cli.parent.parent),
    }
    for i, block in enumerate(_blocks(name)):
        # A command continued over lines is one line (as bash reads it).
        script = block.replace("\\\n", " ")
        for command in NOT_RUN:
            if not command.startswith(("cargo", "pip")):
                script = "\n".join(f"not_run {line!r}" if line.strip().startswith(command) else line for line in script.split("\n"))
        proc = subprocess.run(["bash", "-c", SHIMS + script], cwd=work, env=env, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, f"{name} block {i + 1} failed ({proc.returncode}):\n{block}\n--- stderr\n{proc.stderr[-3000:]}"
    skipped = [line for line in not_run.read_text().splitlines() if line]
    for line in skipped:
        assert any(line.strip("'\"").startswith(c) for c in NOT_RUN), f"{name}: '{line}' was not run and is not in NOT_RUN"
    # What the pages promise of the outputs.
    if name == "README.md":
        assert (work / "report" / "index.html").exists() and (work / "rav4-sweep" / "index.html").exists()
        assert (work / "nightly" / "index.html").exists() and (work / "nightly" / "summary.csv").exists()


def test_the_install_path_is_the_cli() -> None:
    manifest = (ROOT / "crates" / "wsnav-cli" / "Cargo.toml").read_text(encoding="utf-8")
    assert re.search(r'^name = "wsnav-cli"', manifest, flags=re.M)
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "cargo install --path crates/wsnav-cli" in readme
    # The two set-up commands come first, as .ci/run and the README say.
    first = _blocks("README.md")[0].split("\n")
    assert first[0].startswith("cargo run --release --bin wsnav-cli -- demo") and first[1].startswith("./scripts/test.sh")
    assert len(readme.splitlines()) < 200, "the README stays under 200 lines"


def test_user_docs_name_no_issue_numbers() -> None:
    for name in ["README.md", "ARCHITECTURE.md", *DOCS]:
        text = (ROOT / name).read_text(encoding="utf-8")
        assert not re.search(r"\b[Ii]ssues? \d+", text), f"{name} names an issue number"
