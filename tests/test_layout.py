"""The code stays in files a reader can hold: no source file over 1,000 lines in the crates the
faces are made of (wsnav-io, wsnav-cli, wsnav-run, wsnav-py) nor in the Python package."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LIMIT = 1000
TREES = ["crates/wsnav-io", "crates/wsnav-cli", "crates/wsnav-run", "crates/wsnav-py", "python/wsnav"]


def test_no_source_file_is_over_1000_lines():
    long = []
    for tree in TREES:
        for path in sorted((ROOT / tree).rglob("*")):
            if path.suffix in (".rs", ".py", ".pyi") and "target" not in path.parts:
                lines = len(path.read_text(encoding="utf-8").splitlines())
                if lines > LIMIT:
                    long.append(f"{path.relative_to(ROOT)}: {lines} lines")
    assert not long, "split these files: " + "; ".join(long)
