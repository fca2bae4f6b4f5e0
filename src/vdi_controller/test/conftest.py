"""Fixtures of the controller node tests."""

import pytest
from vdi_common.testing import ros_context


@pytest.fixture
def context():
    """Return an initialized rclpy context on a private test domain; shut down afterwards."""
    with ros_context() as context:
        yield context
