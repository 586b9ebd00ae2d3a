"""Checks on a real AX-12 chain. Skipped unless ``FPS_QP_RIG_PORT`` names its serial port.

Optional: ``FPS_QP_RIG_BAUD`` (default 1000000), ``FPS_QP_RIG_IDS`` (default "1 2 3 4 5").
Nothing here enables torque or moves a servo.
"""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from fps_qp.rig.bus import SerialBus
from fps_qp.rig.driver import Ax12Driver
from fps_qp.rig.protocol import Register

PORT = os.environ.get("FPS_QP_RIG_PORT")
pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not PORT, reason="set FPS_QP_RIG_PORT to the rig's serial port"),
]


@pytest.fixture
def driver() -> Iterator[Ax12Driver]:
    bus = SerialBus.open(str(PORT), int(os.environ.get("FPS_QP_RIG_BAUD", "1000000")))
    yield Ax12Driver(bus)
    bus.close()


def ids() -> list[int]:
    return [int(x) for x in os.environ.get("FPS_QP_RIG_IDS", "1 2 3 4 5").split()]


def test_every_servo_answers(driver: Ax12Driver) -> None:
    for servo_id in ids():
        status = driver.ping(servo_id)
        assert status is not None and status.servo_id == servo_id


def test_read_model_and_position(driver: Ax12Driver) -> None:
    for servo_id in ids():
        assert driver.read(servo_id, Register.MODEL_NUMBER, 2) == 12  # AX-12 / AX-12A
        position = driver.read_present_position(servo_id)
        assert position is not None and 0 <= position <= 1023
