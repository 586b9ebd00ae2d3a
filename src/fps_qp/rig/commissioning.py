"""Bringing servos onto the bus: find who answers at which rate, renumber a servo.

New AX-12s all ship as ID 1 at 1 Mbit/s, so a chain is built by connecting one new servo
at a time and renumbering it with :func:`set_servo_id` before connecting the next.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence

from fps_qp.errors import CommError, ConfigError
from fps_qp.rig.bus import SerialBus
from fps_qp.rig.config import AX12_BAUD_RATES, baud_register_value
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.errors import IdInUseError
from fps_qp.rig.protocol import MAX_SERVO_ID

__all__ = ["scan_bus", "set_servo_id", "scan_timeout"]


def scan_timeout(baud_rate: int) -> float:
    """Reply timeout [s] for a scan at ``baud_rate`` [bit/s].

    Covers a USB adapter's 16 ms latency timer, the 500 us factory return delay and the
    two 6-byte packets (10 bits a byte) on the wire.
    """
    return 0.02 + 120.0 / baud_rate


def scan_bus(
    port: str,
    baud_rates: Sequence[int] | None = None,
    ids: Iterable[int] = range(MAX_SERVO_ID + 1),
    timeout_s: float | None = None,
) -> dict[int, list[int]]:
    """PING every ID at every rate and report who answered.

    Protocol 1.0 servos do not answer a broadcast PING, so each ID is pinged in turn (no
    retries): about 254 x 20 ms = 5 s per rate with the default timeout.

    Args:
        port: Serial device.
        baud_rates: Rates to try [bit/s]; default the AX-12 table, fastest first.
        ids: IDs to ping.
        timeout_s: Reply timeout [s]; default :func:`scan_timeout` of each rate.

    Returns:
        ``baud_rate -> IDs that answered`` for every rate tried (empty lists included).

    Raises:
        ConfigError: A rate is not an AX-12 rate.
        PortError: The port does not open.
    """
    rates = list(AX12_BAUD_RATES if baud_rates is None else baud_rates)
    for rate in rates:
        if baud_register_value(rate) is None:
            raise ConfigError("baud", f"{rate} bit/s is not an AX-12 rate")
    id_list = list(ids)
    found: dict[int, list[int]] = {}
    bus = SerialBus.open(port, rates[0], timeout_s=timeout_s or scan_timeout(rates[0]), retries=0)
    try:
        driver = Ax12Driver(bus)
        for rate in rates:
            bus.baud_rate = rate
            bus.timeout_s = timeout_s or scan_timeout(rate)
            found[rate] = [i for i in id_list if driver.is_present(i, retries=0)]
    finally:
        bus.close()
    return found


def set_servo_id(
    port: str,
    old_id: int,
    new_id: int,
    baud_rate: int = 1_000_000,
    timeout_s: float = 0.05,
    retries: int = 3,
    settle_s: float = 0.05,
) -> None:
    """Renumber the servo ``old_id`` to ``new_id`` and check it by PING.

    Connect only the servo to renumber (new servos all answer as ID 1).

    Raises:
        ConfigError: An ID out of 0..253, or ``old_id == new_id``.
        CommError: ``old_id`` does not answer, or the check after the write fails.
        IdInUseError: ``new_id`` already answers.
    """
    for key, value in (("old_id", old_id), ("new_id", new_id)):
        if not 0 <= value <= MAX_SERVO_ID:
            raise ConfigError(key, f"must be 0..{MAX_SERVO_ID}, got {value}")
    if old_id == new_id:
        raise ConfigError("new_id", f"is the same as the old ID ({old_id})")
    bus = SerialBus.open(port, baud_rate, timeout_s=timeout_s, retries=retries)
    try:
        driver = Ax12Driver(bus)
        if not driver.is_present(old_id, retries=retries):
            raise CommError(f"servo {old_id} does not answer on {port} at {baud_rate} bit/s "
                            "(try fps-qp rig scan)")
        if driver.is_present(new_id, retries=retries):
            raise IdInUseError(f"ID {new_id} already answers on {port}: refusing to create a "
                               "duplicate; pick a free ID or disconnect that servo")
        driver.send_set_id(old_id, new_id)
        time.sleep(settle_s)  # the ID lives in EEPROM; the write takes a few ms
        if not driver.is_present(new_id, retries=retries):
            raise CommError(f"after writing ID {new_id} into servo {old_id}, nothing answers "
                            f"as {new_id} on {port}")
        if driver.is_present(old_id, retries=0):
            raise CommError(f"servo {old_id} still answers after renumbering to {new_id}: were "
                            f"several servos with ID {old_id} on the bus? Connect one at a time")
    finally:
        bus.close()
