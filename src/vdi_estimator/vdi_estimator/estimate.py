"""
Estimator output and the pieces every VDI estimator shares (pure Python and numpy, no rclpy).

`Estimate` carries the fields of vdi_msgs/Inclination. The helpers here are used by
`closed_form.py` and `fused.py` alike, so that both report the same statuses and messages:

- `geometry_lengths`: l and d from a Geometry-like object, a geometry fault is a ValueError.
- `split_accel_variance`: the per-axis variances of both accelerometers from a scalar, a per-axis
  triple or a (front, rear) pair of triples.
- `out_of_plane`: |f_y| far above its noise.
- `classify`: status and message from the validity flags of one sample.
- `DeaTiltResolver`: φ and β = θ + φ, the sign of φ resolved with a gyro-propagated β̂.
"""

from dataclasses import dataclass
import math

import numpy as np

STATUS_OK = 0
STATUS_DEGRADED = 1
STATUS_INVALID = 2

MSG_NONFINITE_ACCEL = 'non-finite accelerometer reading'
MSG_NONFINITE_GYRO = 'non-finite gyro reading'
MSG_BAD_VARIANCE = 'invalid sensor variance (negative or non-finite)'
MSG_FREE_FALL = 'free fall: g_tilde below min_g_tilde'
MSG_OUT_OF_PLANE = 'out-of-plane motion: |f_y| far above its noise'
MSG_GYRO_STALE = 'gyro stale: theta_dot integrated from the accelerometers'
MSG_GYRO_STALE_NO_RATE = 'gyro stale: theta_dot unknown (no gyro rate to integrate from)'

# |f_y| counts as out-of-plane motion above OUT_OF_PLANE_SIGMAS sigma plus OUT_OF_PLANE_FLOOR:
# 6 sigma keeps false alarms below 1e-8 per sample; the floor (0.5 m/s^2, about 3 deg of roll at
# rest or 0.05 g of lateral acceleration) tolerates mounting misalignment and a small roll.
OUT_OF_PLANE_SIGMAS = 6.0
OUT_OF_PLANE_FLOOR = 0.5
# g_tilde below gravity by at most PHI_NOISE_SIGMAS standard deviations of g_tilde is noise:
# phi = 0 there; further below, phi is NaN (a vertical base acceleration, which phi ignores).
PHI_NOISE_SIGMAS = 3.0
# Time constant (s) of the correction of the gyro-propagated beta_hat towards theta + phi.
BETA_TIME_CONSTANT = 0.5


@dataclass(frozen=True, slots=True)
class Estimate:
    """One inclination estimate: the fields of vdi_msgs/Inclination, SI units, angles in rad."""

    status: int
    message: str
    theta: float
    theta_dot: float
    theta_ddot: float
    g_tilde: float
    phi: float
    beta: float
    theta_variance: float
    theta_dot_variance: float
    g_tilde_variance: float


def geometry_lengths(geometry):
    """
    Return (l, d) of a geometry; raise ValueError on a geometry fault.

    geometry is any object with `sensor_distance` (l) and `sensor_baseline` (d) attributes
    (`vdi_sim.sensors.Geometry`), or a (sensor_distance, sensor_baseline) pair. Both must be
    finite and positive.
    """
    if hasattr(geometry, 'sensor_distance'):
        lengths = (geometry.sensor_distance, geometry.sensor_baseline)
    else:
        lengths = tuple(geometry)
    for name, value in zip(('sensor_distance', 'sensor_baseline'), lengths):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'geometry fault: {name} must be finite and > 0, got {value!r}')
    return float(lengths[0]), float(lengths[1])


def split_accel_variance(accel_variance, n=None):
    """
    Return the per-axis variances (front x, y, z, rear x, y, z); negative ones become NaN.

    accel_variance is a scalar (every axis of both sensors), a per-axis [x, y, z] (both sensors),
    a per-sensor [front, rear] or [[front x, y, z], [rear x, y, z]]. With n given (a batch of n
    samples) it must broadcast to (n, 2, 3) and six arrays of shape (n,) are returned, otherwise
    six floats. NaN and inf pass through; callers flag them as a bad variance.
    """
    if n is None and isinstance(accel_variance, (int, float)):
        v = float(accel_variance)
        return (v if v >= 0.0 else math.nan,) * 6
    v = np.asarray(accel_variance, dtype=float)
    if n is None and v.shape == (2,):
        v = v[:, np.newaxis]
    v = np.broadcast_to(v, (2, 3) if n is None else (n, 2, 3))
    with np.errstate(invalid='ignore'):
        v = np.where(v >= 0.0, v, math.nan)
    if n is None:
        return tuple(v.ravel().tolist())
    return tuple(v[:, i, j] for i in range(2) for j in range(3))


def out_of_plane(f_y, variance_y):
    """
    Return whether |f_y| is far above its noise (floats or arrays, elementwise).

    True when |f_y| > OUT_OF_PLANE_SIGMAS * sigma_y + OUT_OF_PLANE_FLOOR, written without a
    square root so that it costs a few float operations; NaN inputs give False.
    """
    excess = abs(f_y) - OUT_OF_PLANE_FLOOR
    return (excess > 0.0) & (excess * excess > OUT_OF_PLANE_SIGMAS ** 2 * variance_y)


def classify(bad_accel, bad_gyro, bad_variance, free_fall, out_of_plane_motion, gyro_ok,
             rate_known):
    """
    Return (status, message) of one sample from its validity flags.

    The first INVALID reason wins (non-finite accelerometer, non-finite gyro, bad variance, free
    fall); otherwise the DEGRADED reasons (out-of-plane motion, stale gyro) are joined with '; '.
    rate_known tells whether theta_dot is still known while the gyro is stale.
    """
    if bad_accel:
        return STATUS_INVALID, MSG_NONFINITE_ACCEL
    if bad_gyro:
        return STATUS_INVALID, MSG_NONFINITE_GYRO
    if bad_variance:
        return STATUS_INVALID, MSG_BAD_VARIANCE
    if free_fall:
        return STATUS_INVALID, MSG_FREE_FALL
    if gyro_ok:
        if out_of_plane_motion:
            return STATUS_DEGRADED, MSG_OUT_OF_PLANE
        return STATUS_OK, ''
    stale = MSG_GYRO_STALE if rate_known else MSG_GYRO_STALE_NO_RATE
    if out_of_plane_motion:
        return STATUS_DEGRADED, MSG_OUT_OF_PLANE + '; ' + stale
    return STATUS_DEGRADED, stale


class DeaTiltResolver:
    """
    Tilt φ of the DEA from gravity and β = θ + φ (spec section 3, last paragraphs).

    |φ| = acos(g / g̃) assumes no vertical base acceleration. When g̃ < g by no more than
    PHI_NOISE_SIGMAS standard deviations of g̃, φ = 0; further below, φ and β are NaN.

    The sign of φ is not observable from the accelerometers. β̂ is propagated with the body rate,
    β̂ ← β̂ + ω dt, the sign for which θ + φ is closer to β̂ is taken, and β = θ + φ is output.
    Unlike the spec's β̂ = θ + φ, β̂ is then only corrected towards β with time constant
    `time_constant`: near a zero crossing of φ the noise of acos (√ of the g̃ noise) exceeds |φ|,
    and the mirrored trajectory θ − φ is just as continuous, so setting β̂ = β there lets noise
    flip the branch for good; the filtered β̂ carries the gyro's direction through the crossing.
    A gyro bias b then offsets β̂ (never β) by b · time_constant, harmless for the sign.
    Without history (first sample, after `reset`, after a time stamp that did not increase)
    β̂ = β, with the sign that makes |β| smaller: a body starts near upright. While φ is NaN,
    β̂ keeps being propagated; while ω is unknown (NaN), it is held.
    """

    def __init__(self, gravity, noise_sigmas=PHI_NOISE_SIGMAS, time_constant=BETA_TIME_CONSTANT):
        self._gravity = float(gravity)
        self._noise_sigmas = float(noise_sigmas)
        self._time_constant = float(time_constant)
        self.reset()

    def reset(self):
        """Forget β̂."""
        self._t = math.nan
        self._beta_hat = math.nan

    def tilt_magnitude(self, g_tilde, g_tilde_variance):
        """Return |φ| from g̃ and its variance: 0 within noise below gravity, NaN further below."""
        gravity = self._gravity
        if g_tilde >= gravity:
            return math.acos(gravity / g_tilde)
        # The floor covers rounding when the variance is zero (noise-free input).
        margin = self._noise_sigmas * math.sqrt(max(g_tilde_variance, 0.0)) + 1e-12 * gravity
        if gravity - g_tilde <= margin:
            return 0.0
        return math.nan

    def update(self, t, theta, g_tilde, g_tilde_variance, omega):
        """Return (phi, beta) at time t from θ, g̃, var g̃ and the body rate ω (rad/s)."""
        dt = t - self._t
        self._t = t
        beta_hat = self._beta_hat
        if not dt > 0.0:
            beta_hat = math.nan
        elif omega == omega:
            beta_hat += omega * dt
        phi = self.tilt_magnitude(g_tilde, g_tilde_variance)
        if phi != phi or theta != theta:
            self._beta_hat = beta_hat
            return math.nan, math.nan
        if beta_hat == beta_hat:
            gain = dt / (self._time_constant + dt)
        else:
            beta_hat, gain = 0.0, 1.0
        if abs(theta - phi - beta_hat) < abs(theta + phi - beta_hat):
            phi = -phi
        beta = theta + phi
        # While |φ| is within noise of 0 either sign is as likely: following the chosen one would
        # lock β̂ onto a branch and bias β by the noise of |φ|; following θ keeps the choice fair.
        significant = g_tilde - self._gravity > self._noise_sigmas * math.sqrt(
            max(g_tilde_variance, 0.0))
        self._beta_hat = beta_hat + gain * ((beta if significant else theta) - beta_hat)
        return phi, beta
