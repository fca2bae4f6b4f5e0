"""Fixtures of the controller node tests."""

import random

import pytest
import rclpy
from rclpy.context import Context


@pytest.fixture
def context():
    """Return an initialized rclpy context on a random test domain; shut down afterwards."""
    context = Context()
    rclpy.init(context=context, domain_id=random.randint(150, 230))
    yield context
    context.try_shutdown()
