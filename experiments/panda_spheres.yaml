# A Franka Panda (example-robot-data) reaches past three spheres: the paper's loop on a
# 7-DoF arm in 3-D. The tip moves from the "ready" pose to a goal low and to the left;
# one sphere sits across the straight line between them, two beside the arm's sweep.
# Links are capsules of 6 cm radius around the segments between joint origins; the
# planner keeps the tip 8 cm from every sphere surface (the hand's radius plus 2 cm).
# FPS here raises W when a waypoint is slow (fps.when_slow: increase); the paper's literal
# rule lowers it (on the path planned since the n-D planner, 688 iterations against 749,
# WLN 781: experiments/results/panda). Compare with WLN: --set controller.method=wln; with
# the literal rule: --set fps.when_slow=decrease; every method and solver: experiments/panda.yaml.
robot:
  example_robot_data: panda          # end effector: panda_hand_tcp; fingers locked
  initial_q_deg: [0, -45, 0, -135, 0, 90, 45]
  link_radii: [0.06]
scene:
  goal: [0.45, 0.35, 0.30]
  obstacles:
    - {shape: sphere, center: [0.42, 0.17, 0.40], radius: 0.05}   # across the straight line
    - {shape: sphere, center: [0.15, 0.40, 0.55], radius: 0.06}   # above the arm's sweep
    - {shape: sphere, center: [0.60, 0.05, 0.25], radius: 0.05}   # below and beyond the start
  obstacle_influence: 0.05
planner:
  resolution: 0.01
  clearance: 0.08
  influence: 0.12
controller:
  method: fps
  solver: daqp
  hard_joint_limits: true
  tolerance: 0.005
  gain: 10.0          # K of xdot = K (x_d - x) [1/s], pinned: the default may change
fps:
  when_slow: increase
weights:
  primary: 1.0e5
  obstacle: 2.0e7
  joint_limit: 50
  damping: 50
