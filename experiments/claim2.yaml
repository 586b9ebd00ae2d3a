# Claim 2 of the paper: "GGPM and CLIK fail on the 20-link arm at d0 >= 20 mm", tested on a
# scene whose planned tip path passes about 10 mm from obstacle surfaces
# (experiments/claim2_scene.yaml; on the case-study scene of Tables 1-4 it stays >= 30 mm
# from every surface and GGPM/CLIK never fail there).
#
#   fps-qp compare experiments/claim2.yaml
#
# Iterations and outcomes are deterministic: one repeat per cell.
name: claim2
description: >-
  Claim 2 on a scene whose planned tip path passes about 10 mm from obstacle surfaces
  (claim2_scene.yaml: the case-study scene, two more obstacles, the shortest grid path):
  FPS, WLN, GGPM and CLIK on the 20-link arm (and the 5-link arm) for d0 = 10-40 mm in the
  slow profile of Tables 1-4 (K = 1 1/s, tolerance 5 mm, Wc = 2 per mm^2, closed form).
  CLIK runs twice: on the others' step rule (K_P = K = 1 1/s, no feed-forward, where it is
  GGPM run for run) and on its own (K_P = 10 1/s plus the path's feed-forward, as in Tables 1-4).
  Each FPS cell also gets its constant-weight control.
notes: >-
  The planned path's clearance (the tip path; the planner depends neither on d0 nor on the
  method): on "path 10.5 / 11.0 mm" it passes 10.5 mm from the obstacle at (239, 24) mm and
  11.0 mm from the one at (110, 79) mm; on "path 10.5 / 14.5 mm" (the first of them at
  (239, 28) mm) 14.5 and 10.5 mm; every other obstacle is >= 39.8 mm away. Measured by
  `fps-qp run experiments/claim2_scene.yaml --out /tmp/c2 --set controller.max_iterations=1`
  and `python experiments/results/reproduction_tables.py --path-clearance /tmp/c2`.
base: claim2_scene.yaml
set:
  controller.gain: 1.0          # pinned, as the base
  fps.when_slow: decrease       # the paper's literal rule, pinned
repeats: 1
jobs: 1
budget_s: 120
axes:
  scene:
    path 10.5 / 11.0 mm: {}
    path 10.5 / 14.5 mm:
      scene.obstacles:
        - {center: [0.26, 0.13], radius: 0.012}
        - {center: [0.10, 0.16], radius: 0.012}
        - {center: [0.20, -0.075], radius: 0.012}
        - {center: [0.08, -0.055], radius: 0.012}
        - {center: [0.17, 0.085], radius: 0.012}
        - {center: [0.239, 0.028], radius: 0.012}
        - {center: [0.11, 0.079], radius: 0.012}
  d0:
    key: scene.obstacle_influence
    values: [0.01, 0.02, 0.03, 0.04]
    labels: [10 mm, 20 mm, 30 mm, 40 mm]
  arm:
    20 links:
      robot.urdf: ../urdf/planar_20link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    5 links:
      robot.urdf: ../urdf/planar_5link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0]
  method:
    FPS: {controller.method: fps}
    WLN: {controller.method: wln}
    GGPM: {controller.method: ggpm}
    CLIK (K_P = K, no feed-forward): {controller.method: clik, gradient.kp: 1.0, controller.path_speed: 0.0}
    CLIK (K_P = 10, feed-forward): {controller.method: clik}
controls:
  - name: const
tables:
  - title: "Claim 2, {scene}, d0 = {d0}"
    rows: method
    columns: arm
    baseline: WLN
    metrics: [iterations, wall_time_s, min_clearance_m, max_joint_limit_excess_rad]
