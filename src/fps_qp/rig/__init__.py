"""Dynamixel AX-12 output: Protocol 1.0, units, rig config, player and a virtual rig.

The layers, bottom up:

- :mod:`~fps_qp.rig.protocol`: packet framing, checksum and parsing (pure functions);
- :mod:`~fps_qp.rig.units`: radians <-> ticks and the per-joint mapping (the only place);
- :mod:`~fps_qp.rig.config`: ``rig.yaml`` -> :class:`RigConfig`, validated;
- :mod:`~fps_qp.rig.bus`: a serial port (or a dry-run hex dump) that sends packets and
  frames replies;
- :mod:`~fps_qp.rig.driver`: AX-12 operations (ping, registers, SYNC WRITE of goals);
- :mod:`~fps_qp.rig.trajectory`: ``trajectory.csv``, limit checks, resampling;
- :mod:`~fps_qp.rig.player`: :func:`play`, the stream with its safety stops;
- :mod:`~fps_qp.rig.preparation`: the link to the servos and their preparation;
- :mod:`~fps_qp.rig.signals`: SIGINT, SIGTERM and SIGHUP as stops of the stream;
- :mod:`~fps_qp.rig.log`: ``rig_log.csv``, commanded against measured;
- :mod:`~fps_qp.rig.commissioning`: ``rig scan`` and ``rig set-id``;
- :mod:`~fps_qp.rig.virtual`: :class:`VirtualRig`, AX-12 servos on a pty;
- :mod:`~fps_qp.rig.servo_model`: one simulated AX-12 (control table, instructions);
- :mod:`~fps_qp.rig.cli`: the subcommands.
"""

from fps_qp.rig.bus import Bus, HexDumpBus, SerialBus
from fps_qp.rig.commissioning import scan_bus, set_servo_id
from fps_qp.rig.config import RigConfig, load_rig_config, rig_config_from_mapping
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.errors import (
    ChecksumError,
    IdInUseError,
    NoStatusError,
    PacketError,
    PortError,
    RigLogError,
    TrajectoryError,
)
from fps_qp.rig.player import PlayResult, StopReason, play
from fps_qp.rig.protocol import (
    BROADCAST_ID,
    Instruction,
    Register,
    StatusPacket,
    StreamParser,
    parse_status,
    ping_packet,
    read_packet,
    sync_write_packet,
    write_packet,
)
from fps_qp.rig.signals import SignalInterrupt
from fps_qp.rig.trajectory import Trajectory, read_trajectory
from fps_qp.rig.units import JointMap
from fps_qp.rig.virtual import VirtualRig

__all__ = [
    "Ax12Driver",
    "BROADCAST_ID",
    "Bus",
    "ChecksumError",
    "HexDumpBus",
    "IdInUseError",
    "Instruction",
    "JointMap",
    "NoStatusError",
    "PacketError",
    "PlayResult",
    "PortError",
    "Register",
    "RigConfig",
    "RigLogError",
    "SerialBus",
    "SignalInterrupt",
    "StatusPacket",
    "StopReason",
    "StreamParser",
    "Trajectory",
    "TrajectoryError",
    "VirtualRig",
    "load_rig_config",
    "parse_status",
    "ping_packet",
    "play",
    "read_packet",
    "read_trajectory",
    "rig_config_from_mapping",
    "scan_bus",
    "set_servo_id",
    "sync_write_packet",
    "write_packet",
]
