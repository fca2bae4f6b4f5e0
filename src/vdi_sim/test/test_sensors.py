"""Sensor model against independent 3-D kinematics, closed-form inversion and noise statistics."""

import math

import numpy as np
import pytest
from vdi_sim.plant import Plant, PlantParams
from vdi_sim.sensors import Geometry, SensorSimulator, specific_forces

GEOMETRY = Geometry(sensor_distance=1.7, sensor_baseline=0.4)  # not the defaults: l, d distinct
GRAVITY = 9.79


def body_to_world(beta):
    """Return the rotation whose columns are x_b, y_b, z_b in world coordinates."""
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def kinematic_specific_force(beta, omega, omega_dot, a_h, a_z, offset, distance, gravity):
    """Return the body-frame specific force of a point at (offset, 0, distance) in body axes."""
    rotation = body_to_world(beta)
    r = rotation @ np.array([offset, 0.0, distance])
    rate = np.array([0.0, omega, 0.0])
    rate_dot = np.array([0.0, omega_dot, 0.0])
    acceleration = (np.array([a_h, 0.0, a_z]) + np.cross(rate_dot, r)
                    + np.cross(rate, np.cross(rate, r)))
    return rotation.T @ (acceleration - np.array([0.0, 0.0, -gravity]))


def random_truths(seed, count=40):
    """Yield (actuation, PlantTruth) for random states, efforts and base accelerations."""
    rng = np.random.default_rng(seed)
    params = PlantParams(gravity=GRAVITY)
    for _ in range(count):
        beta, omega = rng.uniform(-1.4, 1.4), rng.uniform(-3.0, 3.0)
        a_h, a_z = rng.uniform(-5.0, 5.0), rng.uniform(-3.0, 3.0)
        torque = Plant(params, 'torque', lambda t, a_h=a_h, a_z=a_z: (a_h, a_z), beta, omega)
        yield 'torque', torque.truth(rng.uniform(-800.0, 800.0))
        force = Plant(params, 'acceleration', lambda t, a_z=a_z: (0.0, a_z), beta, omega)
        yield 'acceleration', force.truth(rng.uniform(-1500.0, 1500.0))


def noise_free_simulator(gyro_bias=0.0):
    return SensorSimulator(GEOMETRY, GRAVITY, 100.0, 0.0, 0.0, gyro_bias=gyro_bias)


def test_readings_match_cross_product_kinematics():
    simulator = noise_free_simulator()
    half = GEOMETRY.sensor_baseline / 2
    modes = set()
    for actuation, truth in random_truths(seed=1):
        modes.add(actuation)
        assert truth.base_acceleration != 0.0 and truth.base_vertical_acceleration != 0.0
        readings = simulator.sample(truth)
        for measured, offset in ((readings.front, half), (readings.rear, -half)):
            expected = kinematic_specific_force(
                truth.beta, truth.omega, truth.omega_dot, truth.base_acceleration,
                truth.base_vertical_acceleration, offset, GEOMETRY.sensor_distance, GRAVITY)
            np.testing.assert_allclose(measured, expected, rtol=0.0, atol=1e-9)
        np.testing.assert_array_equal(readings.gyro, [0.0, truth.omega, 0.0])
    assert modes == {'torque', 'acceleration'}


def test_specific_forces_broadcast_over_arrays():
    rng = np.random.default_rng(2)
    shape = (4, 5)
    beta, omega, omega_dot = (rng.uniform(-1.5, 1.5, shape) for _ in range(3))
    a_h = rng.uniform(-4.0, 4.0, shape)
    a_z = 0.7  # a scalar broadcast against the arrays
    front, rear = specific_forces(GEOMETRY, GRAVITY, beta, omega, omega_dot, a_h, a_z)
    assert front.shape == rear.shape == shape + (3,)
    half = GEOMETRY.sensor_baseline / 2
    for index in np.ndindex(shape):
        args = (beta[index], omega[index], omega_dot[index], a_h[index], a_z)
        for batch, offset in ((front, half), (rear, -half)):
            expected = kinematic_specific_force(*args, offset, GEOMETRY.sensor_distance, GRAVITY)
            np.testing.assert_allclose(batch[index], expected, rtol=0.0, atol=1e-9)
    scalar_front, _ = specific_forces(GEOMETRY, GRAVITY, 0.1, 0.2, 0.3, 0.4, 0.5)
    assert scalar_front.shape == (3,)


def test_closed_form_inversion_recovers_truth():
    simulator = noise_free_simulator()
    d = GEOMETRY.sensor_baseline
    lever = GEOMETRY.sensor_distance / d  # l / d
    for _, truth in random_truths(seed=3):
        readings = simulator.sample(truth)
        zeta1 = readings.front - readings.rear
        zeta2 = 0.5 * (readings.front + readings.rear)
        omega_dot = -zeta1[2] / d
        s = -zeta2[0] - lever * zeta1[2]
        c = zeta2[2] - lever * zeta1[0]
        assert math.atan2(s, c) == pytest.approx(truth.theta, abs=1e-9)
        assert math.hypot(s, c) == pytest.approx(truth.g_tilde, abs=1e-9)
        assert omega_dot == pytest.approx(truth.omega_dot, abs=1e-9)
        assert zeta1[0] == pytest.approx(-d * truth.omega ** 2, abs=1e-9)


def test_gyro_bias_on_pitch_rate_only():
    truth = Plant(beta=0.2, omega=0.3).truth(0.0)
    readings = noise_free_simulator(gyro_bias=0.01).sample(truth)
    np.testing.assert_allclose(readings.gyro, [0.0, 0.31, 0.0], rtol=0.0, atol=1e-15)


def test_noise_std_matches_density():
    rate_hz, accel_density, gyro_density, bias = 200.0, 1.57e-3, 2.62e-4, 0.02
    simulator = SensorSimulator(GEOMETRY, GRAVITY, rate_hz, accel_density, gyro_density,
                                gyro_bias=bias, seed=7)
    truth = Plant(PlantParams(gravity=GRAVITY), beta=0.3, omega=-0.5).truth(10.0)
    samples = [simulator.sample(truth) for _ in range(10000)]
    channels = np.array([np.concatenate((r.front, r.rear, r.gyro)) for r in samples])
    accel_sigma = accel_density * math.sqrt(rate_hz / 2)
    gyro_sigma = gyro_density * math.sqrt(rate_hz / 2)
    expected_sigma = np.array([accel_sigma] * 6 + [gyro_sigma] * 3)
    std = channels.std(axis=0, ddof=1)
    np.testing.assert_allclose(std, expected_sigma, rtol=0.05)
    front, rear = specific_forces(GEOMETRY, GRAVITY, truth.beta, truth.omega, truth.omega_dot,
                                  truth.base_acceleration, truth.base_vertical_acceleration)
    expected_mean = np.concatenate((front, rear, [0.0, truth.omega + bias, 0.0]))
    np.testing.assert_allclose(channels.mean(axis=0), expected_mean,
                               rtol=0.0, atol=5 * expected_sigma.max() / math.sqrt(10000))
    assert samples[0].accel_variance == pytest.approx(accel_sigma ** 2, rel=1e-12)
    assert samples[0].gyro_variance == pytest.approx(gyro_sigma ** 2, rel=1e-12)


def test_default_noise_densities_are_the_datasheet_values():
    simulator = SensorSimulator(rate_hz=10.0)
    assert simulator.accel_sigma == pytest.approx(1.57e-3 * math.sqrt(5.0), rel=1e-12)
    assert simulator.gyro_sigma == pytest.approx(2.62e-4 * math.sqrt(5.0), rel=1e-12)


def stream(seed, count=50):
    simulator = SensorSimulator(seed=seed)
    truth = Plant(beta=0.1).truth(0.0)
    return np.array([np.concatenate((r.front, r.rear, r.gyro))
                     for r in (simulator.sample(truth) for _ in range(count))])


def test_same_seed_bit_identical_different_seed_differs():
    np.testing.assert_array_equal(stream(11), stream(11))
    assert not np.any(stream(11) == stream(12))


@pytest.mark.parametrize('kwargs, name', [
    ({'geometry': Geometry()}, None),
    ({'gravity': 0.0}, 'gravity'),
    ({'rate_hz': -1.0}, 'rate_hz'),
    ({'rate_hz': math.nan}, 'rate_hz'),
    ({'accel_noise_density': -1e-3}, 'accel_noise_density'),
    ({'gyro_noise_density': math.inf}, 'gyro_noise_density'),
    ({'gyro_bias': math.nan}, 'gyro_bias'),
])
def test_simulator_validates_parameters(kwargs, name):
    if name is None:
        SensorSimulator(**kwargs)
        return
    with pytest.raises(ValueError, match=name):
        SensorSimulator(**kwargs)


@pytest.mark.parametrize('field, value', [
    ('sensor_distance', 0.0), ('sensor_baseline', -0.25), ('sensor_baseline', math.nan)])
def test_geometry_validates(field, value):
    with pytest.raises(ValueError, match=field):
        Geometry(**{field: value})
