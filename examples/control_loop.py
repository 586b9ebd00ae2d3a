"""A fixed-rate control loop with a moving target: fps-qp's Controller called once per tick.

    python examples/control_loop.py [--seconds 4] [--rate 50]

The 5-link arm of case study 2 follows a target circling among its obstacles, with the
case study's QP (hard joint bounds, obstacle task). On a real arm, read q from the
encoders instead of integrating it, and send step.q_next (or step.qdot) to the drives.
"""

import argparse
import time

import numpy as np

import fps_qp

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--seconds", type=float, default=4.0, help="how long to run [s]")
parser.add_argument("--rate", type=float, default=50.0, help="control rate [Hz]")
args = parser.parse_args()

# WLN: FPS adapts its weights per target, and this target moves every tick.
config = fps_qp.load_config("experiments/case_study_2.yaml", ["controller.method=wln"])
ctrl = fps_qp.Controller.from_config(config)
dt = 1.0 / args.rate
q = ctrl.q0
errors, late = [], 0
start = time.perf_counter()
for tick in range(int(args.seconds * args.rate)):
    t = tick * dt
    target = np.array([0.28 + 0.03 * np.cos(t), -0.02 + 0.03 * np.sin(t)])   # a 3 cm circle [m]
    velocity = np.array([-0.03 * np.sin(t), 0.03 * np.cos(t)])              # its feed-forward [m/s]
    ctrl.set_target(target, velocity=velocity)
    step = ctrl.step(q, dt)
    if step.fault:
        raise SystemExit(f"stopped: {step.fault[0]}: {step.fault[1]}")
    q = step.q_next                   # a real arm: send q_next, then read the encoders
    errors.append(step.error_m)
    wait = start + (tick + 1) * dt - time.perf_counter()
    if wait > 0:
        time.sleep(wait)
    else:
        late += 1
print(f"{len(errors)} ticks at {args.rate:g} Hz: median tracking error {1000 * np.median(errors[10:]):.2f} mm, "
      f"max {1000 * max(errors[10:]):.2f} mm, {late} ticks late, min clearance "
      f"{1000 * step.min_clearance_m:.1f} mm")
