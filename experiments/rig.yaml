# Dynamixel AX-12 rig used by `fps-qp play RUN_DIR --rig experiments/rig.yaml`.
# Five servos on one half-duplex TTL bus behind a U2D2 / USB2Dynamixel (see docs/rig.md).
# Every key is optional; the value shown is the default unless the comment says otherwise.
# Unknown keys, wrong types and out-of-range values are refused with the key's name.

# Serial device of the USB adapter [path]. Default: none, pass --port on the command line.
# The virtual rig (`fps-qp virtual-rig`) prints a /dev/pts/N path to use instead.
port: /dev/ttyUSB0

# Bus rate [bit/s], default 1000000 (the AX-12 factory setting). Must be an AX-12 rate,
# 2000000/(n+1) for n = 1..254 within 3 %: 1000000, 500000, 400000, 250000, 200000,
# 117647, 57600, 9600. The paper's microcontroller ran the bus at 200000.
baud_rate: 1000000

# Servo ID of each joint, base first [list of int 0..253], default [1, 2, 3, 4, 5].
# Its length is the number of joints; trajectory.csv must have as many joint columns.
ids: [1, 2, 3, 4, 5]

# Direction of each servo relative to its joint [+1 / -1 per joint], default all +1.
# -1 when the servo is mounted so that its positive turn is the joint's negative turn.
signs: [1, 1, 1, 1, 1]

# Servo angle, measured from the servo centre (512 ticks), at which the joint reads zero
# [deg per joint, -150..150], default all 0. Calibrate by reading the servo at joint zero.
offsets_deg: [0, 0, 0, 0, 0]

# Joint limits [deg]: one number L for +-L on every joint, or a list with, per joint,
# either L or [min, max]. Default 100 (the paper's +-100 deg). A trajectory that leaves
# them (or that maps outside the servo's 0..1023 ticks) is refused before anything moves.
joint_limits_deg: 100

# Joint speed limit [rad/s], at least 0.0116 (one register tick) and at most 11.9 (the register's top),
# default 5.9: a margin under the AX-12's no-load 0.169 s/60 deg (6.2 rad/s at 12 V).
# The trajectory is stretched in time so that no joint exceeds it between frames, and
# every servo's moving speed is set to it. Start low (e.g. 1.0) on a new rig.
speed_limit_rad_s: 5.9

# Frame rate of the goal stream [Hz], (0, 1000], default 50. Overridden by --rate.
rate_hz: 50

# Return delay time written to every servo before playing [us, even, 0..508].
# Default: not set (leave the servos' value; the factory value is 500 us). 0 makes each
# READ faster. It is an EEPROM register: set it once here, or leave the key out.
return_delay_us: 0

# Read the present positions back every N frames [frames, >= 1], default 1. The AX-12 has
# no sync read: each read-back costs one READ round trip per servo.
read_every: 1

# What the servos do when the stream ends (completed, Ctrl-C or fault), default hold:
#   hold        torque stays on, the servos hold the last goal
#   torque_off  one broadcast torque-off packet; the arm goes limp
on_stop: hold

# Re-sends of an instruction whose status packet did not arrive [count, 0..100], default 3.
# A damaged status (bad checksum) or a status with error bits is never retried.
retries: 3

# Serial read timeout per status packet [s], (0, 10], default 0.05. Must exceed the USB
# adapter's latency timer (16 ms by default; see docs/rig.md) plus the return delay.
timeout_s: 0.05
