"""
Run a Python program with every rclpy executor wait counted in a file (a load_bench helper).

usage: python bench/wait_count.py COUNT_FILE PROGRAM [ARGS...]

Each wait of an executor (one rcl_wait: an executor pass) adds one to an unsigned 64-bit
counter kept in COUNT_FILE, mapped in memory, so another process reads it at any time with
`read_count` and no signal or message reaches the program. The count costs about a microsecond
per wait, against the 350-450 us of Python an executor pass takes here.
"""

import mmap
import runpy
import struct
import sys

COUNTER = struct.Struct('<Q')


def read_count(path):
    """Return the waits counted so far in path (0 if the program has not started counting)."""
    try:
        with open(path, 'rb') as stream:
            data = stream.read(COUNTER.size)
    except FileNotFoundError:
        return 0
    return COUNTER.unpack(data)[0] if len(data) == COUNTER.size else 0


def count_waits(path):
    """Make every later rclpy WaitSet count its waits in path."""
    from rclpy.impl.implementation_singleton import rclpy_implementation

    with open(path, 'wb') as stream:
        stream.write(bytes(COUNTER.size))
    with open(path, 'r+b') as stream:
        counter = memoryview(mmap.mmap(stream.fileno(), COUNTER.size)).cast('Q')

    class CountingWaitSet(rclpy_implementation.WaitSet):
        def wait(self, timeout):
            counter[0] += 1
            return super().wait(timeout)

    # rclpy.executors builds each pass's wait set from this module attribute.
    rclpy_implementation.WaitSet = CountingWaitSet


def main():
    if len(sys.argv) < 3 or sys.argv[1] in ('-h', '--help'):
        print(__doc__.strip())
        return 0 if sys.argv[1:2] in (['-h'], ['--help']) else 2
    count_waits(sys.argv[1])
    program = sys.argv[2]
    sys.argv = sys.argv[2:]
    runpy.run_path(program, run_name='__main__')
    return 0


if __name__ == '__main__':
    sys.exit(main())
