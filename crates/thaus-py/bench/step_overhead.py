"""The overhead of Planner.step from Python: B1's warm PCL step at m = 20, as the
criterion bench `b1/pcl_warm/20` (crates/thaus/benches/horizon.rs) times it in Rust.

Each sample: a cold solve at the S5 beliefs (untimed), then the timed warm step from the
beliefs the cold plan predicted for stage 1 (thaus::b1::Run::warm). The Python time
includes converting the arguments from NumPy and building the Plan. Also reports the
solver's own solve_time_us of the same steps, measured inside Rust, to separate the
binding's cost from the machine's noise.

    python crates/thaus-py/bench/step_overhead.py [SAMPLES]
"""

import pathlib
import statistics
import sys
import time

import thaus

root = pathlib.Path(__file__).resolve().parents[3]
s = thaus.Scenario.load(root / "data" / "scenarios" / "s5_rendezvous.toml")
robot_mean, robot_cov, divers = s.planning_beliefs()
planner = thaus.Planner(s, mode="pcl", horizon=20)
cold = planner.step(robot_mean, robot_cov, divers)
next_beliefs = cold.predicted_start([d[2] for d in divers])
samples = int(sys.argv[1]) if len(sys.argv) > 1 else 200
wall, inside = [], []
for _ in range(samples):
    planner.reset()
    planner.step(robot_mean, robot_cov, divers)
    t0 = time.perf_counter()
    plan = planner.step(*next_beliefs)
    wall.append((time.perf_counter() - t0) * 1e6)
    inside.append(plan.solve_time_us)
print(f"python Planner.step (warm, pcl, m=20): median {statistics.median(wall):.1f} us "
      f"over {samples} samples; solve_time_us inside Rust: median {statistics.median(inside):.1f} us; "
      f"binding overhead {statistics.median(w - i for w, i in zip(wall, inside)):.1f} us")
