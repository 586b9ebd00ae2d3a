# The UR5 experiment (experiments/ur5_shelf.yaml) across methods and solvers, as panda.yaml
# does for the Panda: FPS (the experiment's rule, raise W when slow, and the paper's literal
# rule), WLN through the closed form and the QP backends of the default install (with hard
# joint bounds), and the closed-form GGPM and CLIK.
#
#   fps-qp compare experiments/ur5.yaml
name: ur5
description: >-
  A UR5 (6 joints, position task in 3-D) reaching into a bay between two vertical posts
  under a sphere (experiments/ur5_shelf.yaml): every method, and FPS/WLN through the closed
  form and the default install's QP backends. QP runs use hard joint bounds; the closed
  form cannot.
base: ur5_shelf.yaml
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
  - title: "UR5 between two posts"
    rows: method
    columns: solver
    baseline: WLN
    metrics: [iterations, wall_time_s, time_per_iteration_s, min_clearance_m, max_joint_limit_excess_rad]
