"""The node tests' one ROS fixture: rclpy initialised once per test module (real DDS, localhost
only and a domain of its own: test/conftest.py), shut down after it."""

from __future__ import annotations

from typing import Iterator

import pytest

rclpy = pytest.importorskip("rclpy")


@pytest.fixture(scope="module")
def ros() -> Iterator[None]:
    """rclpy initialised for the module; nodes built in a test are destroyed by the test
    (``rosutil.spinning``)."""
    rclpy.init()
    yield
    rclpy.try_shutdown()
