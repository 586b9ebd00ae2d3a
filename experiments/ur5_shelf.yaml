# A UR5 (example-robot-data) reaches into a shelf bay between two vertical posts, the
# paper's own obstacle model (infinite vertical cylinders), under a sphere hanging above
# the bay. 6 joints for a 3-D position task: 3 redundant degrees of freedom.
# Links are capsules of 4 cm radius; the planner keeps the tip 6 cm from every surface.
robot:
  example_robot_data: ur5            # end effector: tool0
  initial_q_deg: [0, -90, 90, -90, -90, 0]
  link_radii: [0.04]
scene:
  goal: [0.30, 0.52, 0.30]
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
  solver: daqp
  hard_joint_limits: true
  tolerance: 0.005
  gain: 10.0          # K of xdot = K (x_d - x) [1/s], pinned: the default may change
fps:
  when_slow: increase   # raise W when slow (the paper's literal rule: --set fps.when_slow=decrease)
weights:
  primary: 1.0e5
  obstacle: 2.0e7
  joint_limit: 50
  damping: 50
