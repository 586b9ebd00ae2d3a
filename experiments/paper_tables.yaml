# Tables 1-4 of the paper (Sec. 5.3): FPS, WLN, GGPM and CLIK on the 5- and 20-link arms,
# for the obstacle influence d0 = 10, 20, 30, 40 mm, with Wc lowered to 2 per mm^2.
#
#   fps-qp compare experiments/paper_tables.yaml            # 10 repeats, one run at a time
#   fps-qp compare experiments/paper_tables.yaml --repeats 3
#
# The paper gives no step rule: K = 1 1/s (and FPS's max_count = 40) are the project's
# choice, the "slow profile" in which a waypoint takes tens of iterations. The same tables
# at the default step rule K = 0.5/dt: paper_tables_default_profile.yaml; at K = 10 1/s (the
# default before it): paper_tables_k10.yaml.
#
# Results (runs.csv, summary.md, bar charts) go to experiments/results/paper_tables/; the
# per-run files to its runs/ subdirectory (git-ignored). Re-running resumes.
name: paper_tables
description: >-
  Tables 1-4 of the paper: time of the IK loop and iterations of FPS, WLN, GGPM and CLIK on
  the 5- and 20-link arms for the obstacle influence d0 = 10-40 mm (one table per d0, as in
  the paper), in the slow profile (gain K = 1 1/s, the project's choice: the paper gives no
  step rule; tolerance 5 mm, Wc = 2 per mm^2), every method in the paper's closed form (no
  hard joint bounds). CLIK runs its own rule (K_P = 10 1/s plus the path's feed-forward).
  Each FPS cell also gets its constant-weight control: WLN with the weights FPS ended with.
base: case_study_2.yaml
set:
  controller.solver: closed-form       # the paper's Eq. (22) for FPS and WLN; GGPM and CLIK
  controller.hard_joint_limits: false  # are closed-form methods anyway
  controller.gain: 1.0          # the slow profile: waypoints take tens of iterations
  controller.tolerance: 0.005   # 5 mm, as in the paper
  weights.obstacle: 2.0e6       # Wc = 2 per mm^2 (Tables 1-4), in 1/m^2
  fps.when_slow: decrease       # the paper's literal rule, pinned
repeats: 10
jobs: 1                         # one run at a time: these are timings
budget_s: 120                   # per run; the paper's slowest successful run took 141 s in MATLAB
axes:
  d0:
    key: scene.obstacle_influence
    values: [0.01, 0.02, 0.03, 0.04]
    labels: [10 mm, 20 mm, 30 mm, 40 mm]
  arm:
    5 links:
      robot.urdf: ../urdf/planar_5link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0]
    20 links:
      robot.urdf: ../urdf/planar_20link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  method:
    key: controller.method
    values: [fps, wln, ggpm, clik]
    labels: [FPS, WLN, GGPM, CLIK]
controls:
  - name: const
tables:
  - title: "Table {n}: d0 = {d0}"
    rows: method
    columns: arm
    baseline: WLN
    metrics: [wall_time_s, iterations, time_per_iteration_s, cpu_time_s, fps_final_scale, max_joint_limit_excess_rad]
