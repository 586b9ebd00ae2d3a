# Case study 1 of the paper (Sec. 5.1): the 20-link arm, 20 x 16.75 mm, joints +/-100 deg,
# starting stretched along +x, reaching the goal (2, 140) mm around five obstacles.
# The paper gives no obstacle coordinates; this is fps-qp's documented reconstruction
# (experiments/README.md): five 12 mm obstacles between the stretched arm and the goal,
# two across the tip's path, three beside the links' sweep.
# Weights are the paper's, converted to SI: a weight on a squared length was tuned
# per mm^2 (W = 0.1, Wc = 20), so it is 1e6 times larger per m^2.
robot:
  urdf: ../urdf/planar_20link.urdf
  initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  end_effector: tip
scene:
  goal: [0.002, 0.140]
  obstacles:
    - {center: [0.24, 0.13], radius: 0.012}
    - {center: [0.12, 0.18], radius: 0.012}
    - {center: [0.20, -0.075], radius: 0.012}
    - {center: [0.08, -0.055], radius: 0.012}
    - {center: [0.30, 0.05], radius: 0.012}
  obstacle_influence: 0.02
controller:
  method: fps
  solver: closed-form
  tolerance: 0.005
  max_iterations: 200000
weights:
  primary: 1.0e5       # W  = 0.1 I2 per mm^2
  obstacle: 2.0e7      # Wc = 20 I per mm^2
  joint_limit: 50      # Wl = 50 I
  damping: 50          # Ws = 50 I
