"""
Speed of `reprocess` (the estimator's pure modules over a bag) against real time.

Writes a bag of --duration s of front, rear and gyro samples at --rate-hz (a body swaying on a
swaying base, vdi_sim's sensor model with datasheet noise), then reprocesses it in each mode and
prints the factor over real time, of the wall time and of the CPU time (the wall time of an idle
core; on a loaded machine the wall time is longer). The time is that of the loop over the
messages (reading, synchronizing, estimating, writing); the fixed start-up (the type store, the
bag's index, about a second) is printed apart.

    ./vdi exec python bench/reprocess_bench.py --duration 60
"""

import argparse
import math
from pathlib import Path
import tempfile
import time
from types import SimpleNamespace

import numpy as np
from vdi_analysis.bag import BagWriter
from vdi_analysis.reprocess import reprocess
from vdi_estimator.parameters import ESTIMATOR_SCHEMA
from vdi_sim.sensors import Geometry, SensorSimulator

IMU = 'sensor_msgs/msg/Imu'
SWAY = (0.1, 2 * math.pi * 0.5)         # rad, rad/s: the body's sway
BASE = (1.0, 2 * math.pi * 0.2)         # m/s^2, rad/s: the base's horizontal acceleration


def write_sensor_bag(path, duration, rate_hz, seed=0):
    """Write duration s of /vdi/imu/front, /vdi/imu/rear and /vdi/gyro at rate_hz to path."""
    sensors = SensorSimulator(Geometry(), 9.81, rate_hz, 1.57e-3, 2.62e-4, seed=seed)
    with BagWriter(path) as bag:
        for topic in ('/vdi/imu/front', '/vdi/imu/rear', '/vdi/gyro'):
            bag.add_topic(topic, IMU)
        types = bag.typestore.types
        imu_type, header, stamp, vector, quaternion = (
            types[IMU], types['std_msgs/msg/Header'], types['builtin_interfaces/msg/Time'],
            types['geometry_msgs/msg/Vector3'], types['geometry_msgs/msg/Quaternion'])
        zero = [0.0] * 9
        for k in range(round(duration * rate_hz)):
            t = k / rate_hz
            (a, w), (b, v) = SWAY, BASE
            truth = SimpleNamespace(beta=a * math.sin(w * t), omega=a * w * math.cos(w * t),
                                    omega_dot=-a * w * w * math.sin(w * t),
                                    base_acceleration=b * math.sin(v * t),
                                    base_vertical_acceleration=0.0)
            readings = sensors.sample(truth)
            sec, nanosec = divmod(round(t * 1e9), 10**9)
            accel_cov = [readings.accel_variance, 0.0, 0.0, 0.0, readings.accel_variance, 0.0,
                         0.0, 0.0, readings.accel_variance]
            gyro_cov = [readings.gyro_variance, 0.0, 0.0, 0.0, readings.gyro_variance, 0.0,
                        0.0, 0.0, readings.gyro_variance]
            for topic, frame, accel, gyro in (
                    ('/vdi/imu/front', 'vdi_front', readings.front, None),
                    ('/vdi/imu/rear', 'vdi_rear', readings.rear, None),
                    ('/vdi/gyro', 'vdi_gyro', None, readings.gyro)):
                message = imu_type(
                    header=header(stamp=stamp(sec=sec, nanosec=nanosec), frame_id=frame),
                    orientation=quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                    orientation_covariance=_array([-1.0] + zero[1:]),
                    angular_velocity=vector(*(gyro if gyro is not None else (0.0,) * 3)),
                    angular_velocity_covariance=_array(gyro_cov if gyro is not None
                                                       else [-1.0] + zero[1:]),
                    linear_acceleration=vector(*(accel if accel is not None else (0.0,) * 3)),
                    linear_acceleration_covariance=_array(accel_cov if accel is not None
                                                          else [-1.0] + zero[1:]))
                bag.write(topic, round(t * 1e9), bag.typestore.serialize_cdr(message, IMU))


def _array(values):
    return np.array(values, dtype=float)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=60.0, help='s of samples (60)')
    parser.add_argument('--rate-hz', type=float, default=100.0, help='sample rate (100)')
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / 'sensors'
        write_sensor_bag(bag, options.duration, options.rate_hz)
        for mode in ('closed_form', 'fused'):
            values = ESTIMATOR_SCHEMA.resolve({'mode': mode})
            started = time.perf_counter()
            result = reprocess(bag, Path(folder) / mode, values, progress=True)
            total = time.perf_counter() - started
            print(f"{mode:12s}: {result['sets']} sets of {options.rate_hz:g} Hz data, loop "
                  f"{result['elapsed']:.2f} s = {result['span'] / result['elapsed']:.0f}x real "
                  f"time (CPU {result['cpu']:.2f} s = {result['span'] / result['cpu']:.0f}x, "
                  f"{result['cpu'] / result['sets'] * 1e6:.0f} us per set); with start-up "
                  f"{total:.2f} s ({result['span'] / total:.0f}x); status {result['status']}")


if __name__ == '__main__':
    main()
