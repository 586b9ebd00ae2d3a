# A harder scene for claim 2 of the paper ("GGPM and CLIK fail on the 20-link arm at
# d0 >= 20 mm"): the case-study scene of case_study_1.yaml (20 links, stretched start,
# goal (2, 140) mm, five 12 mm obstacles) with two more 12 mm obstacles on the way, and a
# planner that takes the shortest path (potential_weight 0) instead of keeping away from
# the obstacles, so that the planned tip path passes 10.5 and 11.0 mm from the surfaces of
# the two new obstacles (measured on path.csv: claim2.yaml's notes say how) (planner.clearance keeps it >= 10 mm): on the case-study scene it
# stays >= 30 mm from every surface. The profile of Tables 1-4 (K = 1 1/s, tolerance 5 mm,
# Wc = 2 per mm^2, closed form). Swept over methods, arms and d0 by claim2.yaml.
#
#   fps-qp run experiments/claim2_scene.yaml --plots
robot:
  urdf: ../urdf/planar_20link.urdf
  initial_q_deg: [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
  end_effector: tip
scene:
  goal: [0.002, 0.140]
  obstacles:
    - {center: [0.26, 0.13], radius: 0.012}    # the five of the case studies
    - {center: [0.10, 0.16], radius: 0.012}
    - {center: [0.20, -0.075], radius: 0.012}
    - {center: [0.08, -0.055], radius: 0.012}
    - {center: [0.17, 0.085], radius: 0.012}
    - {center: [0.239, 0.024], radius: 0.012}  # above the stretched arm: the path back along it passes 10.5 mm below
    - {center: [0.11, 0.079], radius: 0.012}   # on the case-study path: the new path passes 11.0 mm beside it
  obstacle_influence: 0.02
planner:
  potential_weight: 0.0   # the shortest path on the grid: along the clearance boundary where it must
controller:
  method: fps
  solver: closed-form      # the paper's Eq. (22); GGPM and CLIK are closed-form methods
  hard_joint_limits: false
  tolerance: 0.005
  max_iterations: 200000
  gain: 1.0                # K of xdot = K (x_d - x) [1/s], pinned: the slow profile of Tables 1-4
fps:
  when_slow: decrease      # the paper's literal rule, pinned
weights:
  primary: 1.0e5           # W  = 0.1 I2 per mm^2
  obstacle: 2.0e6          # Wc = 2 I per mm^2 (Tables 1-4)
  joint_limit: 50          # Wl = 50 I
  damping: 50              # Ws = 50 I
