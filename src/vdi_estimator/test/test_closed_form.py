"""
Closed-form estimator against independent planar kinematics and numpy noise.

Run this file as a script for the per-sample cost of update() and batch().
"""

import math
import timeit
from types import SimpleNamespace

import numpy as np
import pytest
from vdi_estimator import closed_form
from vdi_estimator import make_estimator
from vdi_estimator.closed_form import ClosedFormEstimator
from vdi_estimator.estimate import (
    MSG_BAD_VARIANCE, MSG_FREE_FALL, MSG_GYRO_STALE, MSG_GYRO_STALE_NO_RATE, MSG_NONFINITE_ACCEL,
    MSG_NONFINITE_GYRO, MSG_OUT_OF_PLANE, STATUS_DEGRADED, STATUS_INVALID, STATUS_OK)

L, D = 2.0, 0.25                 # the paper's geometry
GEOMETRY = SimpleNamespace(sensor_distance=L, sensor_baseline=D)
G = 9.81
RHO_A = 1.57e-3                  # m/s^2/sqrt(Hz), ADXL213
RHO_G = 2.62e-4                  # rad/s/sqrt(Hz), ADXRS450
SOURCES = ('accelerometers', 'gyro')


def specific_forces(g_tilde, theta, omega, omega_dot, distance=L, baseline=D):
    """Return (front, rear) body-frame specific forces, shape (..., 3), of the planar model."""
    g_tilde, theta, omega, omega_dot = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (g_tilde, theta, omega, omega_dot)))
    readings = []
    for s in (baseline / 2, -baseline / 2):
        fx = -g_tilde * np.sin(theta) + distance * omega_dot - s * omega ** 2
        fz = g_tilde * np.cos(theta) - s * omega_dot - distance * omega ** 2
        readings.append(np.stack([fx, np.zeros_like(fx), fz], axis=-1))
    return readings


def sigma(density, rate_hz):
    return density * math.sqrt(rate_hz / 2.0)


def run_scalar(estimator, t, front, rear, gyro, accel_variance, gyro_variance, gyro_valid=True):
    """Return update() over the samples as a dict of arrays, like batch()."""
    n = len(t)
    accel_variance = np.broadcast_to(accel_variance, (n,) + np.shape(accel_variance)[1:])
    gyro = np.broadcast_to(gyro, (n,))
    gyro_variance = np.broadcast_to(gyro_variance, (n,))
    gyro_valid = np.broadcast_to(gyro_valid, (n,))
    estimates = [estimator.update(t[k], front[k], rear[k], gyro[k], accel_variance[k],
                                  gyro_variance[k], bool(gyro_valid[k])) for k in range(n)]
    return {name: np.array([getattr(e, name) for e in estimates],
                           dtype=object if name == 'message' else float)
            for name in estimates[0].__dataclass_fields__}


def sway(rate_hz, duration, theta0=0.0, amplitude=0.05, frequency=0.5):
    """Return t, theta, omega, omega_dot of a sinusoidal sway about theta0 on a steady base."""
    t = np.arange(int(round(duration * rate_hz))) / rate_hz
    w = 2 * math.pi * frequency
    return (t, theta0 + amplitude * np.sin(w * t), amplitude * w * np.cos(w * t),
            -amplitude * w * w * np.sin(w * t))


@pytest.mark.parametrize('source', SOURCES)
def test_noise_free_inversion_is_exact(source):
    rng = np.random.default_rng(1)
    n = 2000
    theta = rng.uniform(-math.radians(170), math.radians(170), n)
    g_tilde = rng.uniform(3.0, 20.0, n)
    omega = rng.uniform(-3.0, 3.0, n)
    omega_dot = rng.uniform(-20.0, 20.0, n)
    front, rear = specific_forces(g_tilde, theta, omega, omega_dot)
    bias = 0.02
    t = np.arange(n) * 0.01
    for run in (run_scalar, lambda e, *a: e.batch(*a)):
        est = ClosedFormEstimator(GEOMETRY, centripetal_source=source, gyro_bias=bias)
        out = run(est, t, front, rear, omega + bias, 0.0, 0.0)
        assert np.all(out['status'] == STATUS_OK)
        np.testing.assert_allclose(out['theta'], theta, rtol=0, atol=1e-9)
        np.testing.assert_allclose(out['g_tilde'], g_tilde, rtol=0, atol=1e-9)
        np.testing.assert_allclose(out['theta_ddot'], omega_dot, rtol=0, atol=1e-9)
        np.testing.assert_allclose(out['theta_dot'], omega, rtol=0, atol=1e-12)


@pytest.mark.parametrize('rate_hz, spec_deg', [(10.0, 0.232), (100.0, 0.735)])
def test_noise_matches_analytic_sigma(rate_hz, spec_deg):
    rng = np.random.default_rng(2)
    n = 20000
    sigma_a = sigma(RHO_A, rate_hz)
    analytic = sigma_a * math.sqrt(0.5 + 2 * (L / D) ** 2) / G
    assert math.degrees(analytic) == pytest.approx(spec_deg, rel=0.03)
    front, rear = specific_forces(G, 0.0, 0.0, 0.0)
    front = front + rng.normal(0.0, sigma_a, (n, 3))
    rear = rear + rng.normal(0.0, sigma_a, (n, 3))
    gyro = rng.normal(0.0, sigma(RHO_G, rate_hz), n)
    est = ClosedFormEstimator(GEOMETRY)
    out = est.batch(np.arange(n) / rate_hz, front, rear, gyro, sigma_a ** 2,
                    sigma(RHO_G, rate_hz) ** 2)
    # n samples of Gaussian noise: the sample std has a relative standard error of
    # 1/sqrt(2 n) = 0.5 %, the sample variance sqrt(2 / n) = 1 %; the limits are 5 of them
    # (first-order theory is exact to O(sigma_theta^2) ~ 2e-4 here).
    assert np.std(out['theta']) == pytest.approx(analytic, rel=5 / math.sqrt(2 * n))
    assert np.mean(out['theta_variance']) == pytest.approx(np.var(out['theta']),
                                                           rel=5 * math.sqrt(2 / n))


@pytest.mark.parametrize('source', SOURCES)
@pytest.mark.parametrize('theta0, omega', [(0.5, 0.0), (-0.7, 1.5), (2.5, -2.0), (1.5, 2.0)])
def test_predicted_variance_matches_measured(source, theta0, omega):
    rng = np.random.default_rng(3)
    n, rate_hz = 20000, 100.0
    sigma_a, sigma_g = sigma(RHO_A, rate_hz), sigma(RHO_G, rate_hz)
    front, rear = specific_forces(G, theta0, omega, 0.0)
    front = front + rng.normal(0.0, sigma_a, (n, 3))
    rear = rear + rng.normal(0.0, sigma_a, (n, 3))
    gyro = omega + rng.normal(0.0, sigma_g, n)
    out = ClosedFormEstimator(GEOMETRY, centripetal_source=source).batch(
        np.arange(n) / rate_hz, front, rear, gyro, sigma_a ** 2, sigma_g ** 2)
    # at theta0 = 1.5, var theta ~ var C: with the gyro, 78 % of it is (2 l omega sigma_g)^2.
    # Limit: 5 relative standard errors of a sample variance, 5 sqrt(2 / n) = 5 %.
    tolerance = 5 * math.sqrt(2 / n)
    assert np.mean(out['theta_variance']) == pytest.approx(np.var(out['theta']), rel=tolerance)
    assert np.mean(out['g_tilde_variance']) == pytest.approx(np.var(out['g_tilde']),
                                                             rel=tolerance)


@pytest.mark.parametrize('theta0', [math.pi / 4, -math.pi / 4, math.pi / 3])
def test_per_axis_variances_propagate_with_their_covariance(theta0):
    # Noise only on front x and rear z: var S = var C but cov(S, C) = k sigma^2, which moves
    # var theta by -+12.5 % at +-45 deg; a per-axis z/x imbalance moves it further at 60 deg.
    rng = np.random.default_rng(4)
    n = 40000
    variance = np.array([[4e-4, 1e-12, 1e-12], [1e-12, 1e-12, 4e-4]])
    if theta0 == math.pi / 3:
        variance = np.array([[1e-4, 0.0, 9e-4], [2e-4, 0.0, 4e-4]])
    front, rear = specific_forces(G, theta0, 0.0, 0.0)
    front = front + rng.normal(0.0, np.sqrt(variance[0]), (n, 3))
    rear = rear + rng.normal(0.0, np.sqrt(variance[1]), (n, 3))
    out = ClosedFormEstimator(GEOMETRY).batch(np.arange(n) * 0.01, front, rear, 0.0, variance,
                                              1e-8)
    assert np.mean(out['theta_variance']) == pytest.approx(np.var(out['theta']), rel=0.05)
    assert np.mean(out['g_tilde_variance']) == pytest.approx(np.var(out['g_tilde']), rel=0.05)


@pytest.mark.parametrize('source', SOURCES)
def test_no_drift_with_gyro_bias(source):
    rng = np.random.default_rng(5)
    rate_hz = 100.0
    t, theta, omega, omega_dot = sway(rate_hz, 600.0, theta0=0.08)
    n = t.size
    sigma_a, sigma_g = sigma(RHO_A, rate_hz), sigma(RHO_G, rate_hz)
    front, rear = specific_forces(G, theta, omega, omega_dot)
    front = front + rng.normal(0.0, sigma_a, (n, 3))
    rear = rear + rng.normal(0.0, sigma_a, (n, 3))
    gyro = omega + math.radians(0.5) + rng.normal(0.0, sigma_g, n)
    out = ClosedFormEstimator(GEOMETRY, centripetal_source=source).batch(
        t, front, rear, gyro, sigma_a ** 2, sigma_g ** 2)
    last = slice(n - int(rate_hz), n)
    error = out['theta'][last] - theta[last]
    sigma_mean = math.sqrt(np.mean(out['theta_variance'][last]) / error.size)
    assert abs(np.mean(error)) < 3 * sigma_mean


def dea_ride(rate_hz, duration, amplitude=3.0, period=4.0):
    """Return t, a_h, beta, omega, omega_dot of a body held on the DEA while a_h = A sin(w t)."""
    t = np.arange(int(round(duration * rate_hz))) / rate_hz
    w = 2 * math.pi / period
    a, a_dot, a_ddot = (amplitude * np.sin(w * t), amplitude * w * np.cos(w * t),
                        -amplitude * w * w * np.sin(w * t))
    q = G * G + a * a
    beta = np.arctan2(a, G)
    omega = G * a_dot / q
    omega_dot = G * a_ddot / q - 2 * G * a * a_dot ** 2 / q ** 2
    return t, a, beta, omega, omega_dot


def test_beta_noise_free_follows_the_gyro_through_dea_crossings():
    t, a, beta, omega, omega_dot = dea_ride(100.0, 8.0)
    front, rear = specific_forces(np.hypot(a, G), 0.0, omega, omega_dot)
    out = ClosedFormEstimator(GEOMETRY).batch(t, front, rear, omega, 0.0, 0.0)
    # beta is the gyro integrated with the trapezoid rule, anchored where phi != 0: its error is
    # at most the rule's, sum |omega''| dt^3 / 12 over a half period (|omega''| <= 1.5 rad/s^3
    # here: 200 steps x 1.3e-7 rad), where phi crosses 0 and nothing else anchors it.
    np.testing.assert_allclose(out['beta'], beta, atol=3e-5)
    np.testing.assert_array_equal(out['phi'], out['beta'] - out['theta'])
    assert beta.min() < -0.25 and beta.max() > 0.25


def at_rest(theta=0.1):
    return specific_forces(G, theta, 0.0, 0.0)


@pytest.mark.parametrize('axis', range(6))
@pytest.mark.parametrize('bad', [math.nan, math.inf, -math.inf])
def test_nonfinite_accelerometer_is_invalid(axis, bad):
    front, rear = at_rest()
    (front if axis < 3 else rear)[axis % 3] = bad
    e = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.3, 1e-4, 1e-6)
    assert (e.status, e.message) == (STATUS_INVALID, MSG_NONFINITE_ACCEL)
    for name in ('theta', 'theta_ddot', 'g_tilde', 'phi', 'beta', 'theta_variance',
                 'g_tilde_variance'):
        assert math.isnan(getattr(e, name)), name
    assert e.theta_dot == 0.3


@pytest.mark.parametrize('source', SOURCES)
def test_nonfinite_gyro_is_invalid(source):
    front, rear = at_rest()
    e = ClosedFormEstimator(GEOMETRY, centripetal_source=source).update(
        0.0, front, rear, math.nan, 1e-4, 1e-6)
    assert (e.status, e.message) == (STATUS_INVALID, MSG_NONFINITE_GYRO)
    assert math.isnan(e.theta_dot)
    assert e.theta == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize('accel_variance, gyro_variance', [
    (-1e-4, 1e-6), (math.nan, 1e-6), (math.inf, 1e-6), ([1e-4, -1e-4, 1e-4], 1e-6),
    ([[1e-4] * 3, [1e-4, 1e-4, math.nan]], 1e-6), (1e-4, -1e-6), (1e-4, math.nan)])
def test_bad_variance_is_invalid(accel_variance, gyro_variance):
    front, rear = at_rest()
    e = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.0, accel_variance,
                                             gyro_variance)
    assert (e.status, e.message) == (STATUS_INVALID, MSG_BAD_VARIANCE)
    assert e.theta == pytest.approx(0.1, abs=1e-12)


def test_accel_variance_forms_agree():
    front, rear = at_rest()
    v = [[1e-4, 2e-4, 3e-4], [4e-4, 5e-4, 6e-4]]
    variances = [(1e-4, 1e-4 * np.ones((2, 3))), ([1e-4, 2e-4, 3e-4], [v[0], v[0]]),
                 ((1e-4, 4e-4), [[1e-4] * 3, [4e-4] * 3]), (v, np.array(v))]
    for short, full in variances:
        a = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.0, short, 1e-6)
        b = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.0, full, 1e-6)
        assert a == b and a.status == STATUS_OK
    e = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.0, v, 1e-6)
    assert e.theta_variance != ClosedFormEstimator(GEOMETRY).update(
        0.0, front, rear, 0.0, np.mean(v), 1e-6).theta_variance


def test_gyro_variance_is_ignored_while_gyro_invalid():
    front, rear = at_rest()
    e = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, None, 1e-4, None, False)
    assert e.message == MSG_GYRO_STALE_NO_RATE


@pytest.mark.parametrize('g_tilde', [0.0, 1.0, 1.99])
def test_free_fall_is_invalid(g_tilde):
    front, rear = specific_forces(g_tilde, 0.3, 0.2, 0.5)
    e = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.2, 1e-4, 1e-6)
    assert (e.status, e.message) == (STATUS_INVALID, MSG_FREE_FALL)
    assert math.isnan(e.theta) and math.isnan(e.theta_variance) and math.isnan(e.beta)
    assert e.g_tilde == pytest.approx(g_tilde, abs=1e-12)
    assert e.theta_ddot == pytest.approx(0.5, abs=1e-12) and e.theta_dot == 0.2
    front, rear = specific_forces(2.01, 0.3, 0.2, 0.5)
    assert ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.2, 1e-4, 1e-6).status == 0


@pytest.mark.parametrize('f_y, variance, degraded', [
    (0.8, 1e-4, True), (-0.8, 1e-4, True), (0.4, 1e-4, False), (0.8, 0.01, False),
    (1.2, 0.01, True)])
def test_out_of_plane_motion_is_degraded(f_y, variance, degraded):
    # threshold 6 sigma + 0.5 m/s^2: 0.56 at sigma 0.01, 1.1 at sigma 0.1
    for sensor in (0, 1):
        readings = list(at_rest())
        readings[sensor][1] = f_y
        e = ClosedFormEstimator(GEOMETRY).update(0.0, *readings, 0.0, variance, 1e-6)
        assert (e.status, e.message) == ((STATUS_DEGRADED, MSG_OUT_OF_PLANE) if degraded
                                         else (STATUS_OK, ''))
        assert e.theta == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize('source', SOURCES)
def test_stale_gyro_integrates_the_accelerometers(source):
    rate_hz = 100.0
    t, theta, omega, omega_dot = sway(rate_hz, 2.0, amplitude=0.2, frequency=1.0)
    front, rear = specific_forces(G, theta, omega, omega_dot)
    valid = t < 1.0
    out = ClosedFormEstimator(GEOMETRY, centripetal_source=source).batch(
        t, front, rear, np.where(valid, omega, np.nan), 1e-6, 1e-8, valid)
    stale = ~valid
    assert np.all(out['status'][stale] == STATUS_DEGRADED)
    assert set(out['message'][stale]) == {MSG_GYRO_STALE}
    np.testing.assert_allclose(out['theta'], theta, atol=1e-9)
    # trapezoid error (dt^2 / 12) (omega_ddot(t) - omega_ddot(t0)) <= (w dt)^2 / 6 A w = 8.3e-4
    np.testing.assert_allclose(out['theta_dot'][stale], omega[stale], atol=1e-3)
    assert np.all(np.diff(out['theta_dot_variance'][stale]) > 0)


def test_stale_gyro_without_history_has_no_rate():
    est = ClosedFormEstimator(GEOMETRY)
    front, rear = at_rest()
    for k in range(3):
        e = est.update(k * 0.01, front, rear, math.nan, 1e-4, 1e-6, gyro_valid=False)
        assert (e.status, e.message) == (STATUS_DEGRADED, MSG_GYRO_STALE_NO_RATE)
        assert math.isnan(e.theta_dot) and e.theta == pytest.approx(0.1, abs=1e-12)
    est.update(1.0, front, rear, 0.0, 1e-4, 1e-6)
    assert est.update(1.01, front, rear, 0.0, 1e-4, 1e-6, False).message == MSG_GYRO_STALE
    e = est.update(1.01, front, rear, 0.0, 1e-4, 1e-6, False)     # time did not increase
    assert e.message == MSG_GYRO_STALE_NO_RATE


def test_degraded_reasons_are_joined():
    front, rear = at_rest()
    front[1] = 2.0
    e = ClosedFormEstimator(GEOMETRY).update(0.0, front, rear, 0.0, 1e-4, 1e-6, False)
    assert (e.status, e.message) == (STATUS_DEGRADED,
                                     MSG_OUT_OF_PLANE + '; ' + MSG_GYRO_STALE_NO_RATE)


@pytest.mark.parametrize('geometry', [
    (2.0, 0.0), (2.0, -0.25), (0.0, 0.25), (-2.0, 0.25), (math.nan, 0.25), (2.0, math.inf),
    SimpleNamespace(sensor_distance=2.0, sensor_baseline=0.0)])
def test_geometry_fault_raises_at_construction(geometry):
    with pytest.raises(ValueError, match='geometry fault'):
        ClosedFormEstimator(geometry)


@pytest.mark.parametrize('kwargs', [
    {'gravity': 0.0}, {'gravity': math.nan}, {'min_g_tilde': 0.0},
    {'centripetal_source': 'magnetometer'}, {'gyro_bias': math.inf},
    {'accel_bias': ([0.0, 0.0], [0.0, 0.0, 0.0])}, {'accel_bias': ([0, 0, 0], [0, math.nan, 0])}])
def test_bad_parameters_raise_at_construction(kwargs):
    with pytest.raises(ValueError):
        ClosedFormEstimator(GEOMETRY, **kwargs)


def test_never_raises_on_degenerate_readings():
    est = ClosedFormEstimator(GEOMETRY, centripetal_source='gyro')
    cases = [([0.0] * 3, [0.0] * 3, 0.0), ([1e300] * 3, [-1e300] * 3, 1e300),
             ([math.nan] * 3, [math.inf] * 3, math.inf), (np.zeros(3), np.zeros(3), -0.0)]
    statuses = [est.update(k, front, rear, gyro, 1e-4, 1e-6).status
                for k, (front, rear, gyro) in enumerate(cases)]
    assert statuses[0] == statuses[2] == statuses[3] == STATUS_INVALID


def test_accel_bias_calibration_removes_differential_bias():
    bias = np.array([0.0, 0.0, 0.0098])            # 1 mg on the front z axis
    front, rear = at_rest(0.05)
    e = ClosedFormEstimator(GEOMETRY).update(0.0, front + bias, rear, 0.0, 1e-4, 1e-6)
    assert e.theta - 0.05 == pytest.approx(-(L / D) * bias[2] / G, rel=0.02)
    for est in (ClosedFormEstimator(GEOMETRY, accel_bias=(bias, [0, 0, 0])),
                ClosedFormEstimator(GEOMETRY)):
        est.set_accel_bias(bias, (0.0, 0.0, 0.0))
        e = est.update(0.0, front + bias, rear, 0.0, 1e-4, 1e-6)
        assert e.theta == pytest.approx(0.05, abs=1e-12)
        assert est.accel_bias == (tuple(bias), (0.0, 0.0, 0.0))


def test_gyro_bias_is_subtracted():
    est = ClosedFormEstimator(GEOMETRY, gyro_bias=0.01)
    front, rear = at_rest()
    assert est.update(0.0, front, rear, 0.05, 1e-4, 1e-6).theta_dot == pytest.approx(0.04)
    est.set_gyro_bias(-0.02)
    assert est.gyro_bias == -0.02
    assert est.update(0.01, front, rear, 0.05, 1e-4, 1e-6).theta_dot == pytest.approx(0.07)


def mixed_sequence(rng, n=600):
    """Return batch arguments that visit every status, with per-sample per-axis variances."""
    t, theta, omega, omega_dot = sway(100.0, n / 100.0, amplitude=0.3, frequency=0.7)
    front, rear = specific_forces(G + 0.5 * np.sin(t), theta, omega, omega_dot)
    front = front + rng.normal(0.0, 0.01, (n, 3))
    rear = rear + rng.normal(0.0, 0.01, (n, 3))
    gyro = omega + rng.normal(0.0, 1e-3, n)
    accel_variance = rng.uniform(0.5e-4, 2e-4, (n, 2, 3))
    gyro_variance = np.full(n, 1e-6)
    valid = np.ones(n, dtype=bool)
    valid[100:160] = False
    front[200, 0] = math.nan
    rear[210, 2] = math.inf
    gyro[220] = math.nan
    accel_variance[230, 1, 1] = -1.0
    gyro_variance[240] = math.nan
    front[250:260], rear[250:260] = specific_forces(0.5, 0.0, 0.0, 0.0)
    front[300:320, 1] = 3.0
    front[400:420] = front[400:420] * 1.3     # g_tilde above gravity: phi != 0
    t[500] = t[499]                           # a time stamp that does not increase
    return t, front, rear, gyro, accel_variance, gyro_variance, valid


@pytest.mark.parametrize('source', SOURCES)
def test_batch_equals_update(source):
    args = mixed_sequence(np.random.default_rng(7))
    scalar = run_scalar(ClosedFormEstimator(GEOMETRY, centripetal_source=source,
                                            gyro_bias=1e-3), *args)
    est = ClosedFormEstimator(GEOMETRY, centripetal_source=source, gyro_bias=1e-3)
    half = 350          # the state carries over between batches
    first = est.batch(*(a[:half] for a in args))
    second = est.batch(*(a[half:] for a in args))
    statuses = set(scalar['status'].tolist())
    assert statuses == {STATUS_OK, STATUS_DEGRADED, STATUS_INVALID}
    assert len(set(scalar['message'])) == 7
    for name, values in scalar.items():
        joined = np.concatenate([first[name], second[name]])
        if name == 'message':
            assert joined.tolist() == values.tolist()
        else:
            np.testing.assert_array_equal(joined, values.astype(float), err_msg=name)
    assert first['status'].dtype == np.uint8


def test_reset_forgets_history():
    est = ClosedFormEstimator(GEOMETRY)
    front, rear = at_rest()
    est.update(0.0, front, rear, 0.1, 1e-4, 1e-6)
    est.reset()
    assert est.update(0.01, front, rear, 0.1, 1e-4, 1e-6, False).message == \
        MSG_GYRO_STALE_NO_RATE


def test_make_estimator():
    est = make_estimator('closed_form', geometry=GEOMETRY, centripetal_source='gyro')
    assert isinstance(est, ClosedFormEstimator)
    with pytest.raises(ValueError, match='mode'):
        make_estimator('kalman', geometry=GEOMETRY)


def benchmark(n=20000):
    """Print the per-sample cost of update() and batch() (not a test: timings vary)."""
    rng = np.random.default_rng(0)
    t, theta, omega, omega_dot = sway(100.0, n / 100.0)
    front, rear = specific_forces(G, theta, omega, omega_dot)
    front = front + rng.normal(0.0, 0.01, (n, 3))
    rear = rear + rng.normal(0.0, 0.01, (n, 3))
    for source in SOURCES:
        est = ClosedFormEstimator(GEOMETRY, centripetal_source=source)
        lists = front.tolist(), rear.tolist()
        for label, readings in (('lists', lists), ('ndarrays', (front, rear))):
            f, r = readings
            seconds = min(timeit.repeat(
                lambda: [est.update(t[k], f[k], r[k], 0.1, 1e-4, 1e-6) for k in range(n)],
                number=1, repeat=3))
            print(f'{source:>14} update({label:>8}): {seconds / n * 1e6:6.2f} us/sample')
        seconds = min(timeit.repeat(lambda: est.batch(t, front, rear, omega, 1e-4, 1e-6),
                                    number=1, repeat=3))
        print(f'{source:>14} batch:             {seconds / n * 1e6:6.2f} us/sample')


if __name__ == '__main__':
    benchmark()


def test_sine_and_cosine_terms_are_the_same_on_floats_and_arrays():
    # Their contract with the batch harness: arithmetic only, so N loops as arrays give, bit for
    # bit, what N scalar calls give; the values are the section-3 formulas written out here.
    rng = np.random.default_rng(7)
    lever, d, distance = 0.1, 0.25, 2.0
    fxf, fzf, fxr, fzr = rng.normal(0.0, 5.0, (4, 50))
    vxf, vzf, vxr, vzr = rng.uniform(1e-4, 2e-4, (4, 50))
    omega, var_omega = rng.normal(0.0, 1.0, 50), rng.uniform(1e-6, 1e-5, 50)
    calls = [
        (closed_form.sine_terms, (lever, d, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr)),
        (closed_form.cosine_accelerometers, (lever, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr)),
        (closed_form.cosine_gyro, (lever, distance, fzf, fzr, vzf, vzr, omega, var_omega))]
    for function, arguments in calls:
        arrays = function(*arguments)
        for k in range(50):
            scalars = function(*(a if np.ndim(a) == 0 else float(a[k]) for a in arguments))
            assert [float(x[k]) for x in arrays] == list(scalars), function.__name__
    omega_dot, _, s, var_s, _, _ = closed_form.sine_terms(lever, d, fxf, fzf, fxr, fzr, vxf,
                                                          vzf, vxr, vzr)
    np.testing.assert_allclose(omega_dot, (fzr - fzf) / d, rtol=1e-15)
    np.testing.assert_allclose(s, -(fxf + fxr) / 2 - lever * (fzf - fzr), rtol=1e-12)
    np.testing.assert_allclose(var_s, (vxf + vxr) / 4 + lever ** 2 * (vzf + vzr), rtol=1e-12)
    c, _, _ = closed_form.cosine_accelerometers(lever, fxf, fzf, fxr, fzr, vxf, vzf, vxr, vzr)
    np.testing.assert_allclose(c, (fzf + fzr) / 2 - lever * (fxf - fxr), rtol=1e-12)
    c, var_c, _ = closed_form.cosine_gyro(lever, distance, fzf, fzr, vzf, vzr, omega, var_omega)
    np.testing.assert_allclose(c, (fzf + fzr) / 2 + distance * omega ** 2, rtol=1e-12)
    np.testing.assert_allclose(var_c, (vzf + vzr) / 4 + (2 * distance * omega) ** 2 * var_omega,
                               rtol=1e-12)
