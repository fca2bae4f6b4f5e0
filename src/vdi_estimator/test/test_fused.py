"""Fused estimator against independent kinematics (vdi_sim.sensors) and numpy noise."""

import copy
import math

import numpy as np
import pytest
from vdi_estimator import make_estimator
from vdi_estimator.closed_form import ClosedFormEstimator
from vdi_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID, STATUS_OK
from vdi_estimator.fused import FusedEstimator
from vdi_sim.sensors import Geometry, specific_forces

GEOMETRY = Geometry(sensor_distance=2.0, sensor_baseline=0.25)   # the paper's
G = 9.81
ACCEL_SIGMA = 1.57e-3 * math.sqrt(50.0)    # datasheet noise at 100 Hz
GYRO_SIGMA = 2.62e-4 * math.sqrt(50.0)
RATE = 100.0


def simulate(beta, omega, omega_dot, a_h=0.0, a_z=0.0, rate=RATE, gyro_bias=0.0, seed=0):
    """Return t, front, rear, gyro and truth θ of prescribed body and base motion, with noise."""
    beta, omega, omega_dot, a_h, a_z = np.broadcast_arrays(beta, omega, omega_dot, a_h, a_z)
    t = np.arange(beta.size) / rate
    rng = np.random.default_rng(seed)
    scale = math.sqrt(rate / RATE)
    front, rear = specific_forces(GEOMETRY, G, beta, omega, omega_dot, a_h, a_z)
    front = front + scale * ACCEL_SIGMA * rng.standard_normal(front.shape)
    rear = rear + scale * ACCEL_SIGMA * rng.standard_normal(rear.shape)
    gyro = omega + gyro_bias + scale * GYRO_SIGMA * rng.standard_normal(t.size)
    theta = beta - np.arctan2(a_h, G + a_z)
    return t, front, rear, gyro, theta


def sway(duration, rate=RATE, tilt=0.0, amplitude=math.radians(10.0), frequency=0.5):
    """Return β, ω, ω̇ of a sinusoidal sway sampled at rate."""
    t = np.arange(int(round(duration * rate))) / rate
    w = 2.0 * math.pi * frequency
    return (tilt + amplitude * np.sin(w * t), amplitude * w * np.cos(w * t),
            -amplitude * w * w * np.sin(w * t))


def run(estimator, t, front, rear, gyro, rate=RATE, gyro_valid=True):
    """Return the batch output of an estimator at the datasheet variances for `rate`."""
    scale = rate / RATE
    return estimator.batch(t, front, rear, gyro, scale * ACCEL_SIGMA ** 2,
                           scale * GYRO_SIGMA ** 2, gyro_valid)


def degrees(x):
    return np.degrees(np.asarray(x))


def test_made_by_make_estimator():
    est = make_estimator('fused', geometry=(2.0, 0.25), gravity=G, min_g_tilde=2.0)
    assert isinstance(est, FusedEstimator)


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_unbiased_and_quiet_on_static_tilt(seed):
    n = int(30 * RATE)
    t, front, rear, gyro, theta = simulate(np.full(n, math.radians(10.0)), 0.0, 0.0, seed=seed)
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro)
    closed = run(ClosedFormEstimator(GEOMETRY, G), t, front, rear, gyro)
    settled = t >= 5.0
    error = degrees(fused['theta'] - theta)[settled]
    cf_rms = np.sqrt(np.mean(degrees(closed['theta'] - theta)[settled] ** 2))
    assert np.all(fused['status'] == STATUS_OK)
    assert abs(np.mean(error)) < 0.01           # unbiased (1 mg of accelerometer bias: 0.06 deg)
    assert np.sqrt(np.mean(error ** 2)) < 0.03  # the closed form: 0.73 deg
    assert cf_rms > 0.6


@pytest.mark.parametrize('a_h', [0.0, 2.0])
def test_quieter_than_closed_form_on_a_steady_dea(a_h):
    beta, omega, omega_dot = sway(30.0)
    t, front, rear, gyro, theta = simulate(beta, omega, omega_dot, a_h, seed=3)
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro)
    closed = run(ClosedFormEstimator(GEOMETRY, G), t, front, rear, gyro)
    settled = t >= 5.0
    rms = np.sqrt(np.mean(degrees(fused['theta'] - theta)[settled] ** 2))
    cf_rms = np.sqrt(np.mean(degrees(closed['theta'] - theta)[settled] ** 2))
    assert rms < cf_rms / 20.0
    assert rms < 0.03
    # θ̇ is the rate of θ, ω̇ the body's
    np.testing.assert_allclose(fused['theta_dot'][settled], omega[settled], atol=0.01)
    np.testing.assert_allclose(fused['theta_ddot'][settled], omega_dot[settled], atol=0.1)


def test_theta_variance_is_honest():
    beta, omega, omega_dot = sway(60.0)
    t, front, rear, gyro, theta = simulate(beta, omega, omega_dot, seed=4)
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro)
    settled = t >= 5.0
    normalized = ((fused['theta'] - theta) ** 2 / fused['theta_variance'])[settled]
    assert 0.3 < np.mean(normalized) < 3.0


def test_follows_a_dea_step_within_a_few_samples():
    # a static body, the base steps to +3 m/s^2 at t = 10 s: θ jumps by -17 deg
    n = int(20 * RATE)
    t = np.arange(n) / RATE
    a_h = np.where(t >= 10.0, 3.0, 0.0)
    t, front, rear, gyro, theta = simulate(np.full(n, math.radians(5.0)), 0.0, 0.0, a_h, seed=5)
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro)
    error = np.abs(degrees(fused['theta'] - theta))
    step = int(10 * RATE)
    assert degrees(theta[step - 1] - theta[step]) > 16.0
    # The body is still, so at the jump θ is measured afresh from −ζ2x with ω̇ from the model:
    # noise σ_a / √2 / g = 0.046 deg (100 Hz), not the closed form's 0.73 deg (measured on seeds
    # 0-7: 0.03-0.08 deg in the first 3 samples, 0.08-0.14 deg max after them). Limits: 4 σ for
    # 3 samples, 5.5 σ over 1000 samples (the start of the run included).
    sigma = ACCEL_SIGMA / math.sqrt(2.0) / G * 180.0 / math.pi
    assert np.all(error[step:step + 3] < 4.0 * sigma)
    assert np.all(error[step + 3:] < 5.5 * sigma)
    # quiet again after 1 s: 2x the spec's steady floor of 0.010 deg (seeds 0-7: 0.008-0.013)
    assert np.sqrt(np.mean(error[step + 100:] ** 2)) < 0.02


def test_dea_moving_within_a_sample_window():
    # a base ramping its acceleration over 0.5 s with the body static: θ̇ = −φ̇ while ω = 0
    n = int(20 * RATE)
    t = np.arange(n) / RATE
    a_h = 3.0 * np.clip((t - 10.0) / 0.5, 0.0, 1.0)
    t, front, rear, gyro, theta = simulate(np.zeros(n), 0.0, 0.0, a_h, seed=6)
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro)
    closed = run(ClosedFormEstimator(GEOMETRY, G), t, front, rear, gyro)
    # inside the ramp (and 0.1 s after it), where the DEA moves at 0.6 rad/s
    ramp = (t >= 10.0) & (t < 10.6)
    error = np.abs(degrees(fused['theta'] - theta))[ramp]
    cf_error = np.abs(degrees(closed['theta'] - theta))[ramp]
    # θ has to be measured afresh every sample there (spec 3b), so the closed form's noise,
    # σ_θ = σ_a √(1/2 + 2 (l/d)²) / g = 0.73 deg RMS, is the bound to beat (seeds 0-7: fused
    # 0.57-0.68 deg; the closed form's own 60-sample RMS spreads over 0.62-0.85 deg)
    sigma = ACCEL_SIGMA * math.sqrt(0.5 + 2.0 * 8.0 ** 2) / G * 180.0 / math.pi
    assert np.sqrt(np.mean(cf_error ** 2)) > 0.8 * sigma
    assert np.sqrt(np.mean(error ** 2)) < sigma
    assert np.max(error) < 4.0 * sigma
    settled = t >= 11.5
    assert np.sqrt(np.mean(degrees(fused['theta'] - theta)[settled] ** 2)) < 0.03


def test_body_following_a_fast_dea_step():
    # the base steps by 3 m/s^2 over 0.1 s; a balancing loop (critically damped, 1.5 s) brings
    # the body onto the new DEA: θ jumps by 17 deg within 10 samples while ω̇ changes as fast
    fine = 1e-3
    tf = np.arange(0.0, 12.0, fine)
    a_h = 3.0 * (0.5 - 0.5 * np.cos(math.pi * np.clip((tf - 6.0) / 0.1, 0.0, 1.0)))
    phi = np.arctan2(a_h, G)
    w = math.pi
    beta, omega = np.zeros_like(tf), np.zeros_like(tf)
    for k in range(1, tf.size):   # semi-implicit Euler on the 1 ms grid
        pull = w * w * (phi[k - 1] - beta[k - 1]) - 2 * w * omega[k - 1]
        omega[k] = omega[k - 1] + fine * pull
        beta[k] = beta[k - 1] + fine * omega[k]
    omega_dot = w * w * (phi - beta) - 2 * w * omega
    pick = slice(None, None, int(round(1.0 / (RATE * fine))))
    t, front, rear, gyro, theta = simulate(beta[pick], omega[pick], omega_dot[pick], a_h[pick],
                                           seed=12)
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro)
    closed = run(ClosedFormEstimator(GEOMETRY, G), t, front, rear, gyro)
    error = np.abs(degrees(fused['theta'] - theta))
    cf_error = np.abs(degrees(closed['theta'] - theta))
    # In the edge (and 0.1 s after it) θ is measured afresh each sample with ω̇ from −ζ1z/d:
    # the closed form's noise, σ_θ = σ_a √(1/2 + 2 (l/d)²) / g = 0.73 deg, is the bound (spec 3;
    # seeds 0-5: 0.40-0.69 deg RMS). Peaks near 2 deg are expected there (spec 3b); 4 σ_θ.
    edge = (t >= 6.0) & (t < 6.2)
    sigma = ACCEL_SIGMA * math.sqrt(0.5 + 2.0 * 8.0 ** 2) / G * 180.0 / math.pi
    assert np.sqrt(np.mean(error[edge] ** 2)) < sigma
    assert np.max(error[edge]) < 4.0 * sigma
    # back on the body model within 0.8 s (seeds 0-5: 0.02-0.08 deg), then the steady floor
    assert np.sqrt(np.mean(error[(t >= 6.2) & (t < 7.0)] ** 2)) < 0.15
    steady = (t >= 2.0) & ((t < 5.9) | (t >= 7.0))
    assert np.sqrt(np.mean(error[steady] ** 2)) < 0.03
    assert np.sqrt(np.mean(cf_error[steady] ** 2)) > 20.0 * 0.03


@pytest.mark.parametrize('rate', [10.0, 100.0])
def test_body_held_exactly_on_a_stepping_dea(rate):
    # β = φ through 0.1 s raised-cosine edges of ±3 m/s^2: θ ≡ 0 while ω reaches 9.6 rad/s and
    # ω̇ 276 rad/s^2; at 10 Hz the gyro samples miss the edges entirely
    t = np.arange(int(20 * rate)) / rate
    half, edge = 2.0, 0.1
    k = np.floor(t / half)
    progress = np.clip((t - k * half) / edge, 0.0, 1.0)
    moving = (k > 0) & (progress < 1.0)
    sign = np.where(k % 2 == 0, 1.0, -1.0)
    u = 3.0 / G * sign * np.where(k == 0, 1.0, -np.cos(math.pi * progress))
    u_dot = np.where(moving, 3.0 / G * sign * math.pi / edge * np.sin(math.pi * progress), 0.0)
    u_ddot = np.where(moving, 3.0 / G * sign * (math.pi / edge) ** 2
                      * np.cos(math.pi * progress), 0.0)
    den = 1.0 + u * u
    beta = np.arctan(u)
    omega = u_dot / den
    omega_dot = (u_ddot * den - 2.0 * u * u_dot * u_dot) / (den * den)
    t, front, rear, gyro, theta = simulate(beta, omega, omega_dot, G * u, rate=rate, seed=13)
    assert np.max(np.abs(theta)) < 1e-12
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro, rate)
    closed = run(ClosedFormEstimator(GEOMETRY, G), t, front, rear, gyro, rate)
    after = t >= 1.0
    error = np.abs(degrees(fused['theta']))[after]
    cf_error = np.abs(degrees(closed['theta']))[after]
    # The peaks are at the edge samples, where θ is measured afresh with ω̇ from −ζ1z/d, i.e.
    # from the closed form's noise: at most 10 % above its max (seeds 0-5 and 13: 0.52-1.01 of
    # it). RMS at 100 Hz within the spec's 0.25 deg for a DEA stepping in 0.1 s (seeds 0-5:
    # 0.18-0.21), at 10 Hz, where the edges fall between samples, 0.6 of the closed form's
    # (0.37-0.48)
    assert np.max(error) < 1.1 * np.max(cf_error)
    rms = np.sqrt(np.mean(error ** 2))
    assert rms < (0.25 if rate == 100.0 else 0.6 * np.sqrt(np.mean(cf_error ** 2)))


def test_no_drift_over_600_s_with_gyro_bias():
    rate = 20.0
    bias = math.radians(0.5)
    beta, omega, omega_dot = sway(600.0, rate)
    t, front, rear, gyro, theta = simulate(beta, omega, omega_dot, rate=rate, gyro_bias=bias,
                                           seed=7)
    est = FusedEstimator(GEOMETRY, G)
    fused = run(est, t, front, rear, gyro, rate)
    error = degrees(fused['theta'] - theta)
    early = error[(t >= 10.0) & (t < 70.0)]
    late = error[t >= 540.0]
    assert abs(np.mean(late)) < 0.02 and abs(np.mean(late) - np.mean(early)) < 0.02
    assert np.sqrt(np.mean(error[t >= 10.0] ** 2)) < 0.06
    assert abs(est.gyro_bias_estimate - bias) < math.radians(0.01)


def test_batch_equals_update_loop():
    # steady, a DEA jump, a stale gyro, a NaN reading and a free fall: every branch
    n = 1500
    t = np.arange(n) / RATE
    beta, omega, omega_dot = sway(n / RATE)
    a_h = np.where((t >= 5.0) & (t < 10.0), 2.5, 0.0)
    a_z = np.where((t >= 12.0) & (t < 12.1), -9.5, 0.0)
    t, front, rear, gyro, _ = simulate(beta, omega, omega_dot, a_h, a_z, seed=8)
    front[700, 0] = np.nan
    gyro_valid = np.ones(n, dtype=bool)
    gyro_valid[300:320] = False
    accel_variance, gyro_variance = ACCEL_SIGMA ** 2, GYRO_SIGMA ** 2
    est = FusedEstimator(GEOMETRY, G, gyro_bias=0.001)
    loop = [est.update(t[k], front[k], rear[k], gyro[k], accel_variance, gyro_variance,
                       bool(gyro_valid[k])) for k in range(n)]
    est.reset()
    batch = est.batch(t, front, rear, gyro, accel_variance, gyro_variance, gyro_valid)
    assert set(batch) == set(loop[0].__dataclass_fields__)
    for name, values in batch.items():
        expected = [getattr(e, name) for e in loop]
        if name == 'message':
            assert list(values) == expected
        else:
            np.testing.assert_array_equal(values, np.array(expected, dtype=values.dtype))
    statuses = set(batch['status'].tolist())
    assert statuses == {STATUS_OK, STATUS_DEGRADED, STATUS_INVALID}


def test_validity_is_the_closed_forms():
    n = 600
    beta, omega, omega_dot = sway(n / RATE)
    t, front, rear, gyro, theta = simulate(beta, omega, omega_dot, seed=9)
    front[100] = np.nan                 # non-finite accelerometer: INVALID
    gyro[200] = np.inf                  # non-finite gyro: INVALID
    front[300, 1] = 5.0                 # out-of-plane: DEGRADED
    front[400:] *= 0.05                 # free fall, g̃ below min_g_tilde: INVALID
    rear[400:] *= 0.05
    valid = np.ones(n, dtype=bool)
    valid[250:260] = False              # stale gyro: DEGRADED
    fused = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro,
                gyro_valid=valid)
    closed = run(ClosedFormEstimator(GEOMETRY, G), t, front, rear, gyro,
                 gyro_valid=valid)
    np.testing.assert_array_equal(fused['status'], closed['status'])
    assert list(fused['message']) == list(closed['message'])
    assert set(fused['status'][[100, 200]].tolist()) == {STATUS_INVALID}
    assert fused['status'][300] == STATUS_DEGRADED and fused['status'][255] == STATUS_DEGRADED
    assert np.all(np.isnan(fused['theta'][[100, 450]]))
    # while the gyro is stale, θ stays the filter's: ω is carried by −ζ1z/d, which over 10 samples
    # adds σ_ω̇ dt √10 ≈ 0.02 rad/s to ω and under 0.01 deg to θ; 0.1 deg is 10x the steady floor
    # (seeds 0-7: 0.003-0.04 deg) and 7x below the closed form's noise
    stale_error = np.abs(degrees(fused['theta'][250:260] - theta[250:260]))
    assert np.max(stale_error) < 0.1


def test_invalid_on_nan_then_recovers():
    n = int(20 * RATE)
    beta, omega, omega_dot = sway(n / RATE)
    t, front, rear, gyro, theta = simulate(beta, omega, omega_dot, seed=10)
    bad = int(10 * RATE)
    front[bad, 2] = np.nan
    est = FusedEstimator(GEOMETRY, G)
    out = [est.update(t[k], front[k], rear[k], gyro[k], ACCEL_SIGMA ** 2, GYRO_SIGMA ** 2)
           for k in range(n)]
    assert out[bad].status == STATUS_INVALID and math.isnan(out[bad].theta)
    assert out[bad].message == ClosedFormEstimator(GEOMETRY).update(
        0.0, front[bad], rear[bad], gyro[bad], ACCEL_SIGMA ** 2, GYRO_SIGMA ** 2).message
    after = out[bad + 1:]
    assert all(e.status == STATUS_OK for e in after)
    error = np.abs(degrees([e.theta for e in after] - theta[bad + 1:]))
    assert error[0] < 3.0                                     # restarted from the closed form
    assert np.sqrt(np.mean(error[200:] ** 2)) < 0.03          # quiet again within 2 s
    # the restart kept the learned state honest: variance back to the closed form's level
    assert after[0].theta_variance > 10.0 * out[bad - 1].theta_variance


def test_a_copy_goes_on_as_the_original_would():
    beta, omega, omega_dot = sway(6.0)
    t, front, rear, gyro, _ = simulate(beta, omega, omega_dot, seed=12)
    uninterrupted = run(FusedEstimator(GEOMETRY, G), t, front, rear, gyro)
    est = FusedEstimator(GEOMETRY, G)
    half = t.size // 2
    run(est, t[:half], front[:half], rear[:half], gyro[:half])
    copied = copy.deepcopy(est)
    # the copy first: were its state shared with the original's, the original would differ
    for estimator in (copied, est):
        out = run(estimator, t[half:], front[half:], rear[half:], gyro[half:])
        for name in ('theta', 'theta_variance', 'g_tilde'):
            np.testing.assert_array_equal(out[name], uninterrupted[name][half:])


@pytest.mark.parametrize('corruption', ['omega_dot', 'covariance'])
def test_restarts_when_the_filter_diverges(corruption):
    n = int(10 * RATE)
    beta, omega, omega_dot = sway(n / RATE)
    t, front, rear, gyro, theta = simulate(beta, omega, omega_dot, seed=11)
    est = FusedEstimator(GEOMETRY, G)
    half = n // 2
    run(est, t[:half], front[:half], rear[:half], gyro[:half])
    if corruption == 'omega_dot':
        est._work.x[:, 2] += 5.0   # ω̇ of both models off by 5 rad/s^2, their covariance confident
    else:
        est._work.p[:, 0, 0] = np.nan
    out = run(est, t[half:], front[half:], rear[half:], gyro[half:])
    error = np.abs(degrees(out['theta'] - theta[half:]))
    assert np.all(error < 3.0)                                # back on the closed form at once
    assert np.sqrt(np.mean(error[200:] ** 2)) < 0.05


def test_noise_free_readings_are_exact():
    beta, omega, omega_dot = sway(10.0)
    t = np.arange(beta.size) / RATE
    front, rear = specific_forces(GEOMETRY, G, beta, omega, omega_dot, 1.0, 0.0)
    out = FusedEstimator(GEOMETRY, G).batch(t, front, rear, omega, 0.0, 0.0)
    np.testing.assert_allclose(out['theta'], beta - math.atan2(1.0, G), rtol=0, atol=1e-6)
    np.testing.assert_allclose(out['g_tilde'], math.hypot(1.0, G), rtol=1e-6)


def test_gyro_bias_prior_and_reset():
    bias = math.radians(0.5)
    est = FusedEstimator(GEOMETRY, G, gyro_bias=bias)
    assert est.gyro_bias == bias and est.gyro_bias_estimate == bias
    est.set_gyro_bias(0.0)
    assert est.gyro_bias == 0.0 and est.gyro_bias_estimate == 0.0
    est.set_accel_bias((0.0, 0.0, 0.01), (0.0, 0.0, -0.01))
    assert est.accel_bias == ((0.0, 0.0, 0.01), (0.0, 0.0, -0.01))
    assert math.isnan(est.steady_probability)
    with pytest.raises(ValueError):
        FusedEstimator((2.0, -0.25))


@pytest.mark.parametrize('actuation', ['torque', 'acceleration'])
def test_batch_equals_update_loop_with_applied_effort(actuation):
    n = 600
    beta, omega, omega_dot = sway(n / RATE)
    t, front, rear, gyro, _ = simulate(beta, omega, omega_dot, seed=14)
    effort = 100.0 * np.sin(np.arange(n) * 0.3)
    est = FusedEstimator(GEOMETRY, G, actuation=actuation)
    loop = [est.update(t[k], front[k], rear[k], gyro[k], ACCEL_SIGMA ** 2, GYRO_SIGMA ** 2,
                       applied_effort=effort[k]) for k in range(n)]
    est.reset()
    batch = est.batch(t, front, rear, gyro, ACCEL_SIGMA ** 2, GYRO_SIGMA ** 2,
                      applied_effort=effort)
    for name in ('theta', 'theta_dot', 'theta_variance', 'g_tilde'):
        np.testing.assert_array_equal(batch[name], [getattr(e, name) for e in loop])


def test_closed_form_ignores_the_effort_keywords():
    beta, omega, omega_dot = sway(2.0)
    t, front, rear, gyro, _ = simulate(beta, omega, omega_dot, seed=15)
    plain = run(ClosedFormEstimator(GEOMETRY, G), t, front, rear, gyro)
    told = ClosedFormEstimator(GEOMETRY, G, actuation='torque').batch(
        t, front, rear, gyro, ACCEL_SIGMA ** 2, GYRO_SIGMA ** 2, applied_effort=np.ones(t.size))
    for name in ('theta', 'theta_dot', 'g_tilde', 'beta'):
        np.testing.assert_array_equal(plain[name], told[name])


def test_rejects_an_unknown_actuation():
    with pytest.raises(ValueError, match='actuation'):
        FusedEstimator(GEOMETRY, G, actuation='force')
