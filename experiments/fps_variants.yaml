# Which way should FPS move the weights? (PAPER-NOTES, "FPS"): the paper's literal rule
# lowers the primary weight W when a waypoint is slow; with W = 0.1 against secondary
# weights of 20-50 that shrinks the primary step further. Measured here against WLN and
# the alternatives, over a few max_count / min_count / step settings, each with its
# constant-weight control (WLN at the weights the FPS run ended with): if the control is
# as fast as FPS, the gain comes from the final weights, not from adapting them.
# The default counter setting also sweeps d0 = 10-40 mm (the scene and profile of
# paper_tables.yaml), the other settings run at d0 = 20 mm only.
#
#   fps-qp compare experiments/fps_variants.yaml
name: fps_variants
description: >-
  FPS rules in the slow profile of Tables 1-4 (K = 1 1/s, tolerance 5 mm, Wc = 2 per mm^2,
  closed form): the literal rule (primary weight down when slow), the primary weight up
  when slow, and the secondary weights (obstacle, joint limit, damping) down when slow,
  against WLN, for four counter/step settings at d0 = 20 mm, and for the default setting
  over d0 = 10-40 mm; each FPS cell with its constant-weight control.
base: case_study_2.yaml
set:
  controller.solver: closed-form
  controller.hard_joint_limits: false
  controller.gain: 1.0
  fps.when_slow: decrease    # pinned; the rule axis sets it for its FPS cells
  controller.tolerance: 0.005
  weights.obstacle: 2.0e6
  fps.function: geometric
repeats: 3
jobs: 1
budget_s: 60
axes:
  d0:
    key: scene.obstacle_influence
    values: [0.01, 0.02, 0.03, 0.04]
    labels: [10 mm, 20 mm, 30 mm, 40 mm]
  counts:
    max 40, min 5, x1.5 (default):  {fps.max_count: 40, fps.min_count: 5, fps.step: 1.5}
    max 20, min 5, x1.5:            {fps.max_count: 20, fps.min_count: 5, fps.step: 1.5}
    max 80, min 10, x1.5:           {fps.max_count: 80, fps.min_count: 10, fps.step: 1.5}
    max 40, min 5, x2:              {fps.max_count: 40, fps.min_count: 5, fps.step: 2.0}
  arm:
    5 links:
      robot.urdf: ../urdf/planar_5link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0]
    20 links:
      robot.urdf: ../urdf/planar_20link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  rule:
    literal (W down when slow):
      controller.method: fps
      fps.tasks: [primary]
      fps.when_slow: decrease
    W up when slow:
      controller.method: fps
      fps.tasks: [primary]
      fps.when_slow: increase
    secondary down when slow:
      controller.method: fps
      fps.tasks: [obstacle, joint_limit, damping]
      fps.when_slow: decrease
    WLN:
      controller.method: wln
exclude:                     # the other counter settings at d0 = 20 mm only
  - {d0: [10 mm, 30 mm, 40 mm], counts: ["max 20, min 5, x1.5", "max 80, min 10, x1.5", "max 40, min 5, x2"]}
controls:
  - name: const
tables:
  - title: "FPS rules, {counts}, d0 = {d0}"
    rows: rule
    columns: arm
    baseline: WLN
    metrics: [wall_time_s, iterations, fps_final_scale, fps_weight_changes, min_clearance_m]
