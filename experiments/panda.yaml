# The Panda experiment (experiments/panda_spheres.yaml) across methods and solvers:
# FPS (the paper's literal rule and the rule that raises W when slow) and WLN through the
# closed form and the QP backends of the default install (with hard joint bounds), and the
# closed-form gradient-projection methods GGPM and CLIK.
#
#   fps-qp compare experiments/panda.yaml
#
# The same harness as the paper's tables, on a 7-DoF arm in 3-D, the experiment unchanged.
name: panda
description: >-
  A Franka Panda (7 joints, position task in 3-D) reaching past three spheres
  (experiments/panda_spheres.yaml): every method, and FPS/WLN through the closed form and
  the default install's QP backends. QP runs use hard joint bounds; the closed form cannot.
base: panda_spheres.yaml
set:                                 # pinned; the method axis sets fps.when_slow for its FPS cells
  controller.gain: 10.0              # [1/s]
  fps.when_slow: increase            # the base's (unused by WLN, GGPM, CLIK)
repeats: 3
jobs: 1
budget_s: 120
axes:
  method:
    FPS (literal):
      controller.method: fps
      fps.when_slow: decrease
    FPS (raise W when slow):
      controller.method: fps
      fps.when_slow: increase
    WLN: {controller.method: wln}
    GGPM: {controller.method: ggpm}
    CLIK: {controller.method: clik}
  solver:
    closed form (Eq. 22):
      controller.solver: closed-form
      controller.hard_joint_limits: false
    daqp + hard bounds: {controller.solver: daqp}
    osqp + hard bounds: {controller.solver: osqp}
    proxqp + hard bounds: {controller.solver: proxqp}
exclude:
  - {method: GGPM, solver: [daqp + hard bounds, osqp + hard bounds, proxqp + hard bounds]}
  - {method: CLIK, solver: [daqp + hard bounds, osqp + hard bounds, proxqp + hard bounds]}
tables:
  - title: "Panda among three spheres"
    rows: method
    columns: solver
    baseline: WLN
    metrics: [iterations, wall_time_s, time_per_iteration_s, min_clearance_m, max_joint_limit_excess_rad]
