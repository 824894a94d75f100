"""A command's wall time and the peak memory of it and its descendants together, as a JSON line.

Run: python benchmarks/peak_memory.py COMMAND [ARGUMENT ...], e.g.
`python benchmarks/peak_memory.py hotswarm check --rules commit-no-consecutive-check --fingerprint 64 --workers 2`.

Memory is sampled every 0.2 s as proportional set sizes (a page that k processes share counts
1/k in each: forked workers share their parent's pages, which a sum of resident sizes counts once
per worker); the sum of resident sizes is printed beside it. `/usr/bin/time -v` gives the largest
single process's peak instead, which says nothing of a command's workers.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

import psutil

SAMPLE_SECONDS = 0.2


def sizes(root: psutil.Process) -> tuple[int, int]:
    """(proportional set sizes, resident sizes) of `root` and its descendants, in bytes."""
    pss = rss = 0
    for process in [root, *root.children(recursive=True)]:
        try:
            info = process.memory_full_info()
            pss += getattr(info, "pss", info.rss)
            rss += info.rss
        except psutil.Error:  # gone meanwhile, or not ours to read
            pass
    return pss, rss


def main(command: list[str]) -> int:
    if not command:
        print(__doc__.splitlines()[2], file=sys.stderr)
        return 2
    load = psutil.getloadavg()[0]
    start = time.monotonic()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    root, peak_pss, peak_rss = psutil.Process(child.pid), 0, 0
    while child.poll() is None:
        pss, rss = sizes(root)
        peak_pss, peak_rss = max(peak_pss, pss), max(peak_rss, rss)
        time.sleep(SAMPLE_SECONDS)
    print(json.dumps({"benchmark": "peak-memory", "command": command, "exit_code": child.returncode,
                      "wall_seconds": round(time.monotonic() - start, 1), "peak_pss_mb": round(peak_pss / 2**20),
                      "peak_rss_sum_mb": round(peak_rss / 2**20), "load_average_before": round(load, 2)}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
