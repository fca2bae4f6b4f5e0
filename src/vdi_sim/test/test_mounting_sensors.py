"""SensorSimulator with mounting rotations: readings are R^T (body readings), noise shared."""

import math
from types import SimpleNamespace

import numpy as np
from vdi_common.mounting import rotation_matrix
from vdi_sim.sensors import Geometry, SensorSimulator

SENSORS = ('front', 'rear', 'gyro')


def truth(k):
    return SimpleNamespace(beta=0.1 * math.sin(0.1 * k), omega=0.3 * math.cos(0.1 * k),
                           omega_dot=-0.03 * math.sin(0.1 * k), base_acceleration=0.5,
                           base_vertical_acceleration=-0.2)


def test_rotated_readings_are_the_unrotated_ones_in_the_sensor_frames():
    rng = np.random.default_rng(8)
    for _ in range(20):
        rotations = {name: [rng.uniform(-math.pi / 2, math.pi / 2),
                            rng.uniform(-math.pi / 2, math.pi / 2),
                            rng.uniform(-math.pi, math.pi)] for name in SENSORS}
        plain = SensorSimulator(Geometry(), 9.81, 100.0, gyro_bias=0.01, seed=4)
        rotated = SensorSimulator(Geometry(), 9.81, 100.0, gyro_bias=0.01, seed=4,
                                  rotations=rotations)
        for k in range(10):
            a, b = plain.sample(truth(k)), rotated.sample(truth(k))
            for name in SENSORS:
                # Independent: v_sensor = R^T v_body with R composed from the REP-103 angles.
                np.testing.assert_allclose(
                    getattr(b, name), rotation_matrix(rotations[name]).T @ getattr(a, name),
                    rtol=0.0, atol=1e-14)
            assert (a.accel_variance, a.gyro_variance) == (b.accel_variance, b.gyro_variance)


def test_unrotated_sensors_keep_todays_stream_bit_for_bit():
    plain = SensorSimulator(Geometry(), 9.81, 100.0, seed=9)
    zero = SensorSimulator(Geometry(), 9.81, 100.0, seed=9,
                           rotations={'front': [0.0, 0.0, 0.0], 'gyro': [0.0, 0.0, 0.0]})
    only_rear = SensorSimulator(Geometry(), 9.81, 100.0, seed=9,
                                rotations={'rear': [0.0, 0.0, math.pi / 2]})
    for k in range(50):
        a, b, c = (s.sample(truth(k)) for s in (plain, zero, only_rear))
        for name in SENSORS:
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes()
        assert a.front.tobytes() == c.front.tobytes() and a.gyro.tobytes() == c.gyro.tobytes()
