"""Spin an executor until a condition holds, bounded in time (tools, tests, benchmarks)."""

import time


def spin_until(executor, predicate, timeout, period=0.01):
    """Spin executor until predicate() is true or timeout s passed; return predicate()."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=period)
    return predicate()
