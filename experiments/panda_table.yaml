# A Franka Panda (example-robot-data) reaches under a shelf that stands over a table: the
# hand starts above the table's near edge pointing down and ends under the shelf pointing
# forward and down (a pose task, its approach axis turned 60 deg from the start's). The scene is what a real cell
# holds: a floor and the wall behind the table (half-spaces), the table and a shelf board
# fixed to the wall above it (boxes). Links are capsules of 6 cm radius; the dampers keep them 1 cm off every
# surface and 1 cm from each other (self-collision avoidance, pairs from the Panda's SRDF).
robot:
  example_robot_data: panda          # end effector: panda_hand_tcp; fingers locked
  initial_q_deg: [0, -45, 0, -135, 0, 90, 45]
  link_radii: [0.06]
scene:
  goal: [0.60, 0.0, 0.33]
  goal_orientation: [0.866025, 0.0, 0.5, 0.0]   # the start's turned 60 deg about y: approach axis forward and down
  obstacles:
    - {shape: halfspace, center: [0, 0, 0], normal: [0, 0, 1]}                # the floor
    - {shape: box, center: [0.675, 0.0, 0.10], size: [0.55, 0.90, 0.20]}      # table against the wall, top at 0.20 m
    - {shape: box, center: [0.725, 0.0, 0.50], size: [0.45, 0.90, 0.03]}      # shelf board on the wall, underside 0.485 m
    - {shape: halfspace, center: [0.95, 0, 0], normal: [-1, 0, 0]}            # the wall behind the table
  obstacle_influence: 0.05
planner:
  resolution: 0.01
  clearance: 0.08
  influence: 0.12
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
  gain: 10.0
fps:
  when_slow: increase
weights:
  primary: 1.0e5
  obstacle: 2.0e7
  joint_limit: 50
  damping: 50
