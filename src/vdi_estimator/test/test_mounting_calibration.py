"""calibrate_mounting on simulated rest-then-pitch sessions: accuracy, theta, refusals."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from vdi_common.mounting import rotation_angle, rotation_matrix
from vdi_estimator import make_estimator
from vdi_estimator.mounting_calibration import calibrate_mounting, MountingCalibrationError
from vdi_sim.sensors import Geometry, SensorSimulator

RATE = 100.0
DURATION = 30.0
REST = 8.0
Y = np.array([0.0, 1.0, 0.0])


def random_rotations(rng):
    """One acceptance set: roll, pitch within +-90 deg, yaw within +-180 deg, per sensor."""
    half = math.pi / 2
    return {sensor: [rng.uniform(-half, half), rng.uniform(-half, half),
                     rng.uniform(-math.pi, math.pi)] for sensor in ('front', 'rear', 'gyro')}


def pitching(t, amplitude=math.radians(10.0), frequency=0.5, rest=REST, ramp=2.0,
             axis_of='pitch'):
    """Return (beta, omega, omega_dot): at rest until `rest`, then a sine ramped in over `ramp`."""
    w = 2.0 * math.pi * frequency
    tau = max(t - rest, 0.0)
    gain, gain_rate = (tau / ramp, 1.0 / ramp) if tau < ramp else (1.0, 0.0)
    if tau == 0.0:
        gain_rate = 0.0
    s, c = math.sin(w * tau), math.cos(w * tau)
    return (amplitude * gain * s, amplitude * (gain * w * c + gain_rate * s),
            amplitude * (-gain * w * w * s + 2.0 * gain_rate * w * c))


def session(rotations, seed, trajectory=pitching, duration=DURATION):
    """Return t and the raw sensor-frame readings of a session, datasheet noise at 100 Hz."""
    sensors = SensorSimulator(Geometry(), 9.81, RATE, seed=seed, rotations=rotations)
    t = np.arange(int(duration * RATE)) / RATE
    rows = {'front': [], 'rear': [], 'gyro': []}
    for tk in t:
        beta, omega, omega_dot = trajectory(tk)
        readings = sensors.sample(SimpleNamespace(
            beta=beta, omega=omega, omega_dot=omega_dot, base_acceleration=0.0,
            base_vertical_acceleration=0.0))
        for name, rows_of in rows.items():
            rows_of.append(getattr(readings, name))
    return t, {name: np.array(v) for name, v in rows.items()}, sensors


def thetas(t, readings, rotations, sensors):
    """Return the closed form's theta (rad) with the readings rotated into vdi_body."""
    body = {name: readings[name] @ rotation_matrix(rotations.get(name, [0.0] * 3)).T
            for name in readings}
    estimator = make_estimator('closed_form', geometry=(2.0, 0.25))
    return estimator.batch(t, body['front'], body['rear'], body['gyro'][:, 1],
                           sensors.accel_sigma ** 2, sensors.gyro_sigma ** 2)['theta']


def as_rotations(calibration):
    return {name: getattr(calibration, f'{name}_rotation') for name in ('front', 'rear', 'gyro')}


@pytest.mark.parametrize('seed', range(6))
def test_rotations_within_0_2_deg_and_theta_within_0_05_deg_rms(seed):
    rotations = random_rotations(np.random.default_rng(100 + seed))
    t, readings, sensors = session(rotations, seed)
    calibration = calibrate_mounting(t, readings['front'], readings['rear'], readings['gyro'])
    found = as_rotations(calibration)
    for name in ('front', 'rear'):
        error = rotation_angle(rotation_matrix(found[name]) @ rotation_matrix(rotations[name]).T)
        assert math.degrees(error) < 0.2, name
    # The gyro shows only its pitch axis (a turn about y_b leaves its rate unchanged): that
    # axis, R^T y_b in the gyro frame, must agree.
    axis = rotation_matrix(found['gyro']).T @ Y
    true_axis = rotation_matrix(rotations['gyro']).T @ Y
    assert math.degrees(math.acos(min(1.0, float(axis @ true_axis)))) < 0.2
    # The same noise realization without any rotation (the sim draws it on the body axes).
    t, unrotated, _ = session({}, seed)
    difference = thetas(t, readings, found, sensors) - thetas(t, unrotated, {}, sensors)
    assert math.degrees(math.sqrt(np.mean(difference ** 2))) < 0.05
    assert calibration.rest_samples >= 7.5 * RATE
    # No bias simulated: the mean of 750 rest samples, sigma 1.85e-3 rad/s / sqrt(750).
    assert abs(calibration.pitch_rate_bias) < 5.0 * 1.85e-3 / math.sqrt(750)


def test_gyro_in_an_imu_shares_its_rotation_and_a_wrong_claim_is_refused():
    rotations = random_rotations(np.random.default_rng(7))
    rotations['gyro'] = rotations['front']
    t, readings, _ = session(rotations, 3)
    calibration = calibrate_mounting(t, readings['front'], readings['rear'], readings['gyro'],
                                     gyro_in='front')
    error = rotation_angle(rotation_matrix(calibration.gyro_rotation)
                           @ rotation_matrix(rotations['gyro']).T)
    assert math.degrees(error) < 0.2
    with pytest.raises(MountingCalibrationError, match='not mounted in the rear IMU'):
        calibrate_mounting(t, readings['front'], readings['rear'], readings['gyro'],
                           gyro_in='rear')


@pytest.mark.parametrize('trajectory,words', [
    (lambda t: pitching(t, rest=0.0), 'no rest at the start'),
    (lambda t: pitching(t, rest=40.0), 'no pitching after the rest'),
    (lambda t: pitching(t, amplitude=math.radians(1.0)), 'pitching too small'),
])
def test_sessions_that_do_not_excite_an_axis_are_refused(trajectory, words):
    rotations = random_rotations(np.random.default_rng(11))
    t, readings, _ = session(rotations, 4, trajectory)
    with pytest.raises(MountingCalibrationError, match=words):
        calibrate_mounting(t, readings['front'], readings['rear'], readings['gyro'])


def test_rolling_instead_of_pitching_is_refused():
    # A roll about the front-rear baseline: both accelerometers lie on the rotation axis, so
    # front - rear shows no angular acceleration (made here from a pitching session whose gyro
    # and accelerometers are turned by 90 deg of yaw, and whose pair reads the same).
    t, readings, _ = session({}, 5)
    turn = rotation_matrix([0.0, 0.0, math.pi / 2])
    centre = 0.5 * (readings['front'] + readings['rear']) @ turn.T
    noise = 0.011 * np.random.default_rng(0).standard_normal(centre.shape)
    with pytest.raises(MountingCalibrationError, match='angular acceleration'):
        calibrate_mounting(t, centre, centre + noise, readings['gyro'] @ turn.T)


def test_yawing_while_pitching_is_refused():
    t, readings, _ = session({}, 6)
    gyro = readings['gyro'].copy()
    gyro[:, 2] += np.where(t > REST, 0.2 * np.sin(2.0 * math.pi * 0.13 * t), 0.0)
    with pytest.raises(MountingCalibrationError, match='not about one axis'):
        calibrate_mounting(t, readings['front'], readings['rear'], gyro)
