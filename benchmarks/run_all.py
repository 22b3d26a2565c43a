"""Run every benchmark script in this folder, one after another, and print their output.

Usage: `make bench` or `.venv/bin/python benchmarks/run_all.py [NAME ...] [--smoke]`.
Numbers on a shared 2-core machine are noisy: each script reports ratios measured side by side where it can.
`--smoke` is passed to every script: its tiny, few-iteration run that only checks the script still works (what
tests/test_benchmarks.py runs; the numbers mean nothing).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="script names without .py (default: every script)")
    parser.add_argument("--smoke", action="store_true", help="run each script's --smoke mode")
    args = parser.parse_args(argv)
    scripts = sorted(p for p in HERE.glob("*.py") if p.name != "run_all.py" and not p.name.startswith("_"))
    if args.names:
        unknown = sorted(set(args.names) - {p.stem for p in scripts})
        if unknown:
            parser.error(f"unknown benchmark {', '.join(unknown)}; have: {', '.join(p.stem for p in scripts)}")
        scripts = [p for p in scripts if p.stem in args.names]
    failed = []
    for script in scripts:
        print(f"\n=== {script.stem}{' (--smoke)' if args.smoke else ''} ===", flush=True)
        if subprocess.call([sys.executable, str(script), *(["--smoke"] if args.smoke else [])]) != 0:
            failed.append(script.stem)
    if failed:
        print(f"\nfailed: {', '.join(failed)}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
