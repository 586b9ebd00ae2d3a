# Case studies 1 and 2 of the paper (Sec. 5.1-5.2): WLN against FPS on the 20- and 5-link
# arms with the case-study weights (W = 0.1, Wc = 20 per mm^2, Wl = Ws = 50). The paper:
# FPS 24.65 % faster on 20 links (34.94 vs 46.37 s), 36.07 % on 5 links (5.63 vs 8.81 s).
#
#   fps-qp compare experiments/case_studies.yaml
#
# Axes beyond the paper's: the form of the solve (the case-study configs' QP with hard joint
# bounds, and the paper's closed form of Eq. 22) and the gain K of xdot = K e (the default
# step rule 0.5/dt, where a waypoint takes one to two iterations; 10 1/s, the default before
# it; and the slow profile 1 1/s, in which a waypoint takes tens of iterations, so that
# FPS's counter has something to count; all are the project's choice, since the paper
# gives no step rule). Every FPS cell gets its constant-weight
# control: WLN with the weights FPS ended with.
name: case_studies
description: >-
  Case studies 1 (20 links) and 2 (5 links): FPS against WLN with the case-study weights, in
  the case-study configs' QP form (Eq. 19 with hard joint bounds, daqp) and in the paper's
  closed form (Eq. 22), at the default step rule K = 0.5/dt (50 1/s at dt = 0.01 s), at K = 10 1/s
  (the default before it) and in the slow profile K = 1 1/s.
  Each FPS cell also gets its constant-weight control (WLN at the weights FPS ended with).
base: case_study_2.yaml
set:                                 # pinned (the profile axis pins controller.gain)
  fps.when_slow: decrease            # the paper's literal rule
repeats: 10
jobs: 1
budget_s: 120
axes:
  profile:
    K = 0.5/dt (default): {controller.gain: 50.0}
    K = 10 1/s: {controller.gain: 10.0}
    K = 1 1/s (slow profile): {controller.gain: 1.0}
  form:
    QP + hard bounds (daqp):
      controller.solver: daqp
      controller.hard_joint_limits: true
    closed form (Eq. 22):
      controller.solver: closed-form
      controller.hard_joint_limits: false
  arm:
    20 links (case study 1):
      robot.urdf: ../urdf/planar_20link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    5 links (case study 2):
      robot.urdf: ../urdf/planar_5link.urdf
      robot.initial_q_deg: [0, 0, 0, 0, 0]
  method:
    key: controller.method
    values: [fps, wln]
    labels: [FPS, WLN]
controls:
  - name: const
tables:
  - title: "Case studies: {form}, {profile}"
    rows: method
    columns: arm
    baseline: WLN
    metrics: [wall_time_s, iterations, time_per_iteration_s, cpu_time_s, fps_final_scale, max_joint_limit_excess_rad]
