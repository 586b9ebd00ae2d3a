# Eq. (19) as a QP through every installed qpsolvers backend, against the closed form of
# Eq. (22), with and without hard joint-position bounds (controller.hard_joint_limits).
#
#   fps-qp compare experiments/solvers.yaml
#
# The unconstrained QP has the closed form's solution, so without bounds every backend
# should follow the closed form's trajectory; q_deviation_rad is the largest difference of
# the final configuration from the reference backend's (daqp), same arm, same bounds.
name: solvers
description: >-
  WLN (Eq. 22) in closed form and as the QP of Eq. (19) through every installed qpsolvers
  backend, on the case-study scenes (5 and 20 links, case-study weights, default gain),
  without and with hard joint-position bounds: time per iteration, iterations, and the
  agreement of the final configuration with the reference backend (daqp).
base: case_study_2.yaml
set:
  controller.method: wln
  controller.gain: 10.0         # pinned [1/s]
  fps.when_slow: decrease       # pinned (unused by WLN)
repeats: 5
jobs: 1
budget_s: 60
axes:
  arm:
    5 links:
      robot.urdf: ../urdf/planar_5link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0]
    20 links:
      robot.urdf: ../urdf/planar_20link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  bounds:
    soft only (Eq. 10):
      controller.hard_joint_limits: false
    hard joint bounds:
      controller.hard_joint_limits: true
  solver:
    key: controller.solver
    values: [closed-form, installed]
exclude:
  - {solver: closed-form, bounds: hard joint bounds}   # the closed form has no inequalities
reference: {solver: daqp}
tables:
  - title: "QP backends, {arm}"
    rows: solver
    columns: bounds
    metrics: [time_per_iteration_s, iterations, wall_time_s, q_deviation_rad, max_joint_limit_excess_rad]
