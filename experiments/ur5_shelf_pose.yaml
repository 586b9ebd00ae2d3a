# experiments/ur5_shelf.yaml with a pose task: the UR5 (example-robot-data) reaches into the
# shelf bay between two vertical posts (the paper's infinite cylinders), under a sphere
# hanging above it, and turns its tool from pointing down (the start) to pointing
# horizontally into the bay (+y): the goal orientation is the start's turned 90 deg about
# the world x axis. ur5_shelf.yaml (position task) stays as it is: its results are quoted.
# Links are capsules of 4 cm radius; the planner keeps the tip 6 cm from every surface; the
# dampers keep the links 1 cm off the obstacles and off each other (pairs from the UR5's SRDF).
robot:
  example_robot_data: ur5            # end effector: tool0
  initial_q_deg: [0, -90, 90, -90, -90, 0]
  link_radii: [0.04]
scene:
  goal: [0.30, 0.52, 0.30]
  goal_orientation: [0.5, -0.5, -0.5, -0.5]   # the start's (tool down) turned 90 deg about x: tool along +y
  obstacles:
    - {shape: cylinder, center: [0.46, 0.40], radius: 0.025}      # right post of the bay
    - {shape: cylinder, center: [0.12, 0.52], radius: 0.025}      # left post of the bay
    - {shape: sphere, center: [0.32, 0.38, 0.58], radius: 0.07}   # hanging above the bay
  obstacle_influence: 0.05
planner:
  resolution: 0.01
  clearance: 0.06
  influence: 0.10
controller:
  method: fps
  task: pose
  solver: daqp
  hard_joint_limits: true
  obstacle_dampers: true
  safety_distance: 0.01
  damper_influence: 0.05
  self_collision_avoidance: true
  tolerance: 0.005
  gain: 10.0          # K of xdot = K (x_d - x) [1/s], pinned: the default may change
fps:
  when_slow: increase
weights:
  primary: 1.0e5
  obstacle: 2.0e7
  joint_limit: 50
  damping: 50
