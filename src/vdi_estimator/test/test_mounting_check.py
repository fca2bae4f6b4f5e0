"""MountingMonitor: silent on consistent readings, each wrong mounting flagged within 1 s."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from vdi_common.mounting import Mounting
from vdi_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK
from vdi_estimator.mounting_check import mounting_message, mounting_status, MountingMonitor
from vdi_sim.sensors import Geometry, SensorSimulator

RATE = 100.0
SENSORS = ('front', 'rear', 'gyro')


def sway(t, tilt=0.0, amplitude=0.1, frequency=0.5):
    """Return (beta, omega, omega_dot) of a sway: beta = tilt + amplitude sin(2 pi f t)."""
    w = 2.0 * math.pi * frequency
    return (tilt + amplitude * math.sin(w * t), amplitude * w * math.cos(w * t),
            -amplitude * w * w * math.sin(w * t))


def watch(true_rotations, configured, duration=1.0, trajectory=sway, seed=0, rate=RATE):
    """Return [(t, failed checks)] of the monitor over a run, readings rotated as configured."""
    sensors = SensorSimulator(Geometry(), 9.81, rate, seed=seed, rotations=true_rotations)
    mountings = {name: Mounting(configured.get(name, [0.0] * 3)) for name in SENSORS}
    monitor = MountingMonitor((2.0, 0.25))
    accel = (sensors.accel_sigma ** 2,) * 3
    gyro = (sensors.gyro_sigma ** 2,) * 3
    out = []
    for k in range(int(duration * rate)):
        t = k / rate
        beta, omega, omega_dot = trajectory(t)
        readings = sensors.sample(SimpleNamespace(
            beta=beta, omega=omega, omega_dot=omega_dot, base_acceleration=0.0,
            base_vertical_acceleration=0.0))
        body = {name: mountings[name].to_body(getattr(readings, name)) for name in SENSORS}
        out.append((t, monitor.update(t, body['front'], body['rear'], accel, accel,
                                      (body['gyro'], gyro))))
    return out


def first_flag(history):
    return next(((t, failed) for t, failed in history if failed), None)


def acceptance_sets(count=20, seed=13):
    """Return the acceptance rotations: roll, pitch within +-90 deg, yaw within +-180 deg."""
    rng = np.random.default_rng(seed)
    return [{name: [rng.uniform(-math.pi / 2, math.pi / 2), rng.uniform(-math.pi / 2, math.pi / 2),
                    rng.uniform(-math.pi, math.pi)] for name in SENSORS} for _ in range(count)]


def cases(rotations):
    """Yield (name, true, configured): each sensor left unconfigured, all, all alike."""
    for left in SENSORS:
        yield left, rotations, {n: r for n, r in rotations.items() if n != left}
    yield 'all', rotations, {}
    yield 'alike', {name: rotations['front'] for name in SENSORS}, {}


@pytest.mark.parametrize('seed', range(3))
@pytest.mark.parametrize('tilt', [0.0, 0.17])
def test_consistent_readings_are_never_flagged(seed, tilt):
    rotations = acceptance_sets(1, seed)[0]
    history = watch(rotations, rotations, duration=20.0, seed=seed,
                    trajectory=lambda t: sway(t, tilt=tilt))
    assert first_flag(history) is None


@pytest.mark.parametrize('index', range(20))
def test_every_acceptance_set_left_unconfigured_is_flagged_within_one_second(index):
    rotations = acceptance_sets()[index]
    for name, true, configured in cases(rotations):
        flag = first_flag(watch(true, configured, duration=1.0, seed=index))
        assert flag is not None, (name, true)


@pytest.mark.parametrize('true,check', [
    ({'gyro': [0.0, 0.0, math.pi / 2]}, 'gyro_off_axis'),
    ({'front': [0.0, 0.0, math.pi / 2]}, 'centripetal'),
    # The whole set yawed by 180 deg: a mirrored body with theta's sign reversed.
    ({name: [0.0, 0.0, math.pi] for name in SENSORS}, 'angular_acceleration'),
    # Mounted upside down: the readings of a hanging pendulum.
    ({name: [math.pi, 0.0, 0.0] for name in SENSORS}, 'upright'),
])
def test_each_check_catches_its_case(true, check):
    history = watch(true, {}, duration=1.0, trajectory=lambda t: sway(t, tilt=0.17))
    flag = first_flag(history)
    assert flag is not None and check in flag[1], flag


def test_harmless_gyro_turn_about_the_pitch_axis_is_not_flagged():
    # A gyro turned about y_b still measures the pitch rate exactly: nothing to flag.
    assert first_flag(watch({'gyro': [0.0, 1.2, 0.0]}, {}, duration=5.0)) is None


def test_stale_gyro_sets_keep_the_pair_checks():
    monitor = MountingMonitor((2.0, 0.25))
    variance = (1.2e-4,) * 3
    for k in range(60):
        failed = monitor.update(k / RATE, (0.0, 0.5, 9.81), (0.0, 0.0, 9.81), variance,
                                variance, None)
    assert failed == ('lateral',) and 'lateral residual 0.5' in monitor.details
    monitor.reset()
    assert monitor.update(1.0, (0.0, 0.0, 9.81), (0.0, 0.0, 9.81), variance, variance,
                          None) == ()


def test_failed_checks_degrade_ok_and_degraded_estimates_and_leave_invalid_ones():
    text = mounting_message(('lateral', 'sideways'))
    assert text.startswith('mounting: ') and 'lateral, sideways' in text
    assert mounting_status(STATUS_OK, '', ('lateral', 'sideways')) == (STATUS_DEGRADED, text)
    assert mounting_status(STATUS_DEGRADED, 'gyro stale', ('lateral', 'sideways')) == \
        (STATUS_DEGRADED, 'gyro stale; ' + text)
    assert mounting_status(STATUS_INVALID, 'free fall', ('upright',)) == \
        (STATUS_INVALID, 'free fall')
    for status, message in ((STATUS_OK, ''), (STATUS_DEGRADED, 'gyro stale')):
        assert mounting_status(status, message, ()) == (status, message)
