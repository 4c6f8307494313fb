"""Vectorised FK through Python on 1,000,000 rows from home, against the
same rows in Rust (examples/fk_batch.rs): `python3 python/benches/fk_1m.py`.
Prints the median of 5 runs, time per pose."""

import statistics
import time

import numpy as np

import hexcal

robot = hexcal.Robot.example()
poses = hexcal.random_poses(robot, 10_000, seed=1)
legs = np.tile(robot.ik(poses), (100, 1))  # 1,000,000 rows
robot.fk(legs[:10_000])
times = []
for _ in range(5):
    t = time.perf_counter()
    out = robot.fk(legs)
    times.append(time.perf_counter() - t)
assert np.abs(out - np.tile(poses, (100, 1))).max() < 1e-9
m = statistics.median(times)
print(f"python fk, 1,000,000 rows from home: median {m:.3f} s, {m * 1e6 / len(legs):.3f} us per pose")
