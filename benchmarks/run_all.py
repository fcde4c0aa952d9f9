"""Run every benchmark of this folder, one after the other, each printing its table.

    python benchmarks/run_all.py            # all
    python benchmarks/run_all.py model fit  # only bench_model.py and bench_fit.py
    python benchmarks/run_all.py --quick    # a shorter run of each (passed on to each script)

Timings are wall-clock medians on this machine; each script compares its
methods side by side in one run, so ratios are meaningful even on a busy
machine. The README's table comes from a full run.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    flags = [a for a in args if a.startswith("-")]
    names = [a for a in args if not a.startswith("-")]
    scripts = sorted(HERE.glob("bench_*.py"))
    if names:
        scripts = [s for s in scripts if s.stem.removeprefix("bench_") in names]
    print(f"# handtrack benchmarks on {os.cpu_count()} cores, Python {sys.version.split()[0]}")
    failed = 0
    for script in scripts:
        print(f"\n## {script.stem}\n", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.call([sys.executable, str(script), *flags])
        print(f"({script.name}: {time.perf_counter() - t0:.0f} s, exit {rc})", flush=True)
        failed += rc != 0
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
