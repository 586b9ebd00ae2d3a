# Case study 1 of the paper (Sec. 5.1): the 20-link arm, 20 x 16.75 mm, joints +/-100 deg,
# starting stretched along +x, reaching the goal (2, 140) mm around five obstacles.
# The paper gives no obstacle coordinates; this is fps-qp's documented reconstruction
# (experiments/README.md): five 12 mm obstacles between the stretched arm and the goal:
# one across the straight line from start to goal, two beside the tip's path, two beside
# the links' sweep below it.
# Weights are the paper's, converted to SI: a weight on a squared length was tuned
# per mm^2 (W = 0.1, Wc = 20), so it is 1e6 times larger per m^2.
robot:
  urdf: ../urdf/planar_20link.urdf
  initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  end_effector: tip
scene:
  goal: [0.002, 0.140]
  obstacles:
    - {center: [0.26, 0.13], radius: 0.012}    # above the tip's path
    - {center: [0.10, 0.16], radius: 0.012}    # above the path near the goal
    - {center: [0.20, -0.075], radius: 0.012}  # below the links' sweep
    - {center: [0.08, -0.055], radius: 0.012}  # below the first links
    - {center: [0.17, 0.085], radius: 0.012}   # across the straight line start -> goal
  obstacle_influence: 0.02
controller:
  method: fps
  # Eq. (19) as a QP with hard joint bounds. The paper's joint-limit weight (Wl = 50) only
  # damps a joint's motion near its limit: in closed form the 5-link arm passes +/-100 deg
  # by 3-5 deg on the way to this goal (the 20-link arm stays inside). Hard bounds keep
  # every iteration inside the limits (a result the rig can play). The paper's Eq. (22):
  #   --set controller.solver=closed-form --set controller.hard_joint_limits=false
  solver: daqp
  hard_joint_limits: true
  tolerance: 0.005
  max_iterations: 200000
  gain: 10.0          # K of xdot = K (x_d - x) [1/s], pinned: the default may change
fps:
  when_slow: decrease  # the paper's literal rule (W down when slow), pinned
weights:
  primary: 1.0e5       # W  = 0.1 I2 per mm^2
  obstacle: 2.0e7      # Wc = 20 I per mm^2
  joint_limit: 50      # Wl = 50 I
  damping: 50          # Ws = 50 I
