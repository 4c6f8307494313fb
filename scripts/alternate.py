#!/usr/bin/env python3
"""Time builds of hexcal against each other, alternating their runs.

The project's VM changes speed by up to two times between spells, so two
builds timed one after the other can differ by more than any change
between them. This script runs the builds in turn (A B, B A, A B, ...), N
times each, and prints for each build the medians of the wall time, the
user and system CPU times and the minor page faults (from getrusage).

Usage: scripts/alternate.py N 'COMMAND WITH BIN' BUILD...

BIN in the command is replaced by each build's path; the command runs in
the current directory, its output is discarded, and a failing run stops
the script. Example (BENCHMARKS.md, "Start-up and page faults"):

    scripts/alternate.py 20 'BIN plan --robot nominal.toml --method m3 --count 16 --out p.csv' \\
        ./hexcal-old ./hexcal-new
"""

import resource
import shlex
import statistics
import subprocess
import sys
import time


def run_once(command):
    """Wall seconds, user and system seconds, minor faults of one run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (
        wall,
        after.ru_utime - before.ru_utime,
        after.ru_stime - before.ru_stime,
        after.ru_minflt - before.ru_minflt,
    )


def main(argv):
    if len(argv) < 4 or "BIN" not in argv[2]:
        sys.exit(__doc__)
    try:
        n = int(argv[1])
    except ValueError:
        sys.exit(f"alternate.py: N must be a whole number, not {argv[1]!r}")
    template, builds = argv[2], argv[3:]
    runs = {b: [] for b in builds}
    for i in range(n):
        for b in builds if i % 2 == 0 else builds[::-1]:
            command = [b if w == "BIN" else w for w in shlex.split(template)]
            try:
                runs[b].append(run_once(command))
            except subprocess.CalledProcessError as e:
                sys.exit(f"alternate.py: {shlex.join(command)} failed with status {e.returncode}")
    for b in builds:
        med = [statistics.median(r[k] for r in runs[b]) for k in range(4)]
        print(
            f"{b}: wall {med[0] * 1e3:.3f} ms, user {med[1] * 1e3:.3f} ms, "
            f"system {med[2] * 1e3:.3f} ms, minor faults {med[3]:.0f} (medians of {n})"
        )


if __name__ == "__main__":
    main(sys.argv)
