"""The project speaks of itself as software: no numbered work periods, issue numbers or host-load words.

A figure carries a date and a commit (records/); a numbered work period, an issue number or the load of the host a
figure was measured on mean nothing to a user. This greps the README, docs, model cards, records, code, tests and benchmarks and names every line.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# Assembled from parts so that this file does not match itself.
PATTERN = re.compile(
    r"\bsession[s]? [0-9]+|\bissues? #?[0-9]+|" + "quiet" + " host|" + "loaded" + " host", re.IGNORECASE
)
TREES = ("docs", "xr1cli", "tests", "benchmarks", "records")
FILES = ("README.md", "CHANGELOG.md")
SKIP_SUFFIXES = {".png", ".mcap", ".safetensors", ".pyc", ".mp4", ".jpg", ".parquet", ".gz", ".zip", ".bin"}


def scanned_files() -> list[Path]:
    paths = [ROOT / f for f in FILES if (ROOT / f).is_file()]
    paths += sorted(ROOT.glob("checkpoints/*/README.md"))
    for tree in TREES:
        for path in sorted((ROOT / tree).rglob("*")):
            if path.is_file() and path.suffix not in SKIP_SUFFIXES and "__pycache__" not in path.parts:
                paths.append(path)
    return paths


def matches(path: Path) -> list[str]:
    try:
        text = path.read_text(encoding="utf-8")
    except (UnicodeDecodeError, OSError):
        return []
    rel = path.relative_to(ROOT)
    return [f"{rel}:{n}: {line.strip()[:100]}" for n, line in enumerate(text.splitlines(), 1) if PATTERN.search(line)]


def test_the_pattern_finds_what_it_must() -> None:
    hits = (
        "since sess" + "ion 8",
        "Sess" + "ions 6-7 shipped",
        "the commit iss" + "ue #12 measured",
        "main before iss" + "ue 15",
        "on a Quiet" + " Host",
    )
    for line in hits:
        assert PATTERN.search(line), line
    for line in ("a session of keyboard teleop", "see issue tracker", "the host is idle"):
        assert not PATTERN.search(line), line


def test_no_history_words_in_docs_code_tests_or_model_cards() -> None:
    found = [hit for path in scanned_files() for hit in matches(path)]
    assert not found, f"{len(found)} line(s) describe the project by its history:\n" + "\n".join(found)
