"""
Mounting calibration (numpy only): each sensor's rotation from a rest-then-pitch session.

The session: the body held upright at rest (at least MIN_REST s), then pitched back and forth
about y_b. The physics used, body frame (vdi-model.md section 2):

- at rest each accelerometer reads g z_b: the mean rest reading is z_b in that sensor's frame
  (two of its three angles; the rest attitude defines theta = 0);
- pitching keeps every specific force in the x_b-z_b plane (f_y = 0), so y_b in an
  accelerometer's frame is the normal of the plane its readings span (the smallest singular
  vector), and the gyro's rate is about y_b: its principal direction is y_b in the gyro frame;
- the signs: zeta1_z = (f_front - f_rear) . z_b = -d omega_dot ties the gyro axis's sign to the
  accelerometers' z (so it is known which way is forward), and f . x_b = -g sin(beta) + l omega_dot
  - s omega^2, with beta integrated from the gyro, ties each accelerometer's x_b to it.

Each accelerometer's rotation then solves Wahba's problem for the vector pairs (z_b, z_sensor) and
(y_b, y_sensor) (SVD). The gyro only reveals its y_b: a rotation about y_b leaves its pitch rate
unchanged, so it is neither observable nor relevant; `calibrate_mounting` returns the least
rotation that puts the measured axis on y_b, or, with gyro_in='front' / 'rear' (the gyro is that
IMU's), that accelerometer's rotation after checking the axis agrees.
A session that does not excite an axis is refused with the reason (`MountingCalibrationError`).
"""

from dataclasses import dataclass
import math

import numpy as np

from vdi_common.mounting import rotation_angle, rpy_from_matrix
from vdi_estimator.estimate import geometry_lengths

MIN_REST = 1.0             # s of rest at the start
MOTION_RATE = 0.02         # rad/s above the rest noise: the body moves
REST_ACCEL = 0.1           # m/s^2: the std of a resting accelerometer (noise) stays below
MIN_PITCH_RMS = math.radians(2.0)   # RMS pitch from the rest attitude while pitching
MAX_OFF_AXIS = 0.1         # RMS rate off the principal axis / on it: more is a roll or a yaw
SIGN_SIGMAS = 5.0          # a sign decided by a correlation needs this many standard errors
GYRO_AXIS_TOLERANCE = math.radians(2.0)   # gyro_in: its axis and that IMU's y_b must agree


class MountingCalibrationError(ValueError):
    """A session from which the mounting cannot be calibrated; the message says why."""


@dataclass(frozen=True)
class MountingCalibration:
    """The rotations ([roll, pitch, yaw] rad, as the *_rotation parameters) and figures."""

    front_rotation: list
    rear_rotation: list
    gyro_rotation: list
    rest_samples: int
    pitch_rms: float          # rad, of the pitching from the rest attitude
    gyro_bias: list           # rad/s, mean rest rate in the gyro frame
    pitch_rate_bias: float    # rad/s, its pitch component: the estimator's gyro_bias


def _unit(v):
    return v / np.linalg.norm(v)


def wahba(body, sensor, weights):
    """Return R minimizing sum w |b - R s|^2 over the vector pairs (rows of body, sensor)."""
    b = (np.asarray(weights)[:, np.newaxis] * np.asarray(body)).T @ np.asarray(sensor)
    u, _, vt = np.linalg.svd(b)
    return u @ np.diag([1.0, 1.0, np.linalg.det(u) * np.linalg.det(vt)]) @ vt


def _least_rotation(a, b):
    """Return the rotation of least angle taking unit vector a to unit vector b."""
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        if c > 0.0:
            return np.eye(3)
        # Opposite: half a turn about any axis normal to a.
        k = _unit(np.cross(a, np.eye(3)[np.argmin(np.abs(a))]))
        return 2.0 * np.outer(k, k) - np.eye(3)
    k = axis / s
    cross = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + s * cross + (1.0 - c) * cross @ cross


def _rest_length(t, gyro, accelerations):
    """Return the number of samples of the initial rest: until the gyro leaves its rest noise."""
    first = t <= t[0] + MIN_REST
    if t[-1] - t[0] < MIN_REST or first.sum() < 10:
        raise MountingCalibrationError(f'session shorter than {MIN_REST} s of rest')
    spread = max(float(gyro[first].std(axis=0).max()) / MOTION_RATE,
                 *(float(f[first].std(axis=0).max()) / REST_ACCEL for f in accelerations))
    if spread > 1.0:
        raise MountingCalibrationError(
            f'no rest at the start: hold the body upright and still for at least {MIN_REST} s '
            'before pitching it')
    bias = gyro[first].mean(axis=0)
    deviation = np.linalg.norm(gyro - bias, axis=1)
    smooth = max(1, int(round(0.1 * first.sum() / MIN_REST)))
    deviation = np.convolve(deviation, np.ones(smooth) / smooth, mode='same')
    limit = (deviation[first].mean() + 6.0 * deviation[first].std() + MOTION_RATE)
    moving = np.flatnonzero(deviation > limit)
    end = moving[0] - smooth if moving.size else len(t)
    if end <= 0 or t[end - 1] - t[0] < MIN_REST:
        raise MountingCalibrationError(
            f'no rest at the start: hold the body upright and still for at least {MIN_REST} s '
            'before pitching it')
    return end


def _significant(value, standard_error, what):
    if not abs(value) > SIGN_SIGMAS * standard_error:
        raise MountingCalibrationError(f'{what} not excited enough to tell its sign '
                                       f'({value:.3g}, standard error {standard_error:.3g})')
    return 1.0 if value > 0.0 else -1.0


def _correlation_sign(signal, reference, what):
    """Return the sign of sum(signal reference), refusing one within noise of zero."""
    residual = signal - reference * np.dot(signal, reference) / np.dot(reference, reference)
    # Standard error of sum(s r) for white residuals: std(residual) |r|.
    return _significant(float(np.dot(signal, reference)),
                        float(residual.std() * np.linalg.norm(reference)), what)


def calibrate_mounting(t, front, rear, gyro, geometry=(2.0, 0.25), gravity=9.81, gyro_in=None):
    """
    Return the MountingCalibration of a rest-then-pitch session; raise MountingCalibrationError.

    t: (N,) s, increasing; front, rear: (N, 3) raw specific forces in their sensor frames
    (m/s^2); gyro: (N, 3) raw angular velocity in the gyro frame (rad/s). geometry: (l, d) or an
    object with sensor_distance, sensor_baseline. gyro_in: None, or 'front' / 'rear' when the gyro
    is that accelerometer's IMU (then it shares its rotation).
    """
    distance, baseline = geometry_lengths(geometry)
    t = np.asarray(t, dtype=float)
    readings = {name: np.asarray(v, dtype=float).reshape(len(t), 3)
                for name, v in (('front', front), ('rear', rear), ('gyro', gyro))}
    if not all(np.isfinite(v).all() for v in readings.values()) or not np.isfinite(t).all():
        raise MountingCalibrationError('non-finite samples in the session')
    if np.any(np.diff(t) <= 0.0):
        raise MountingCalibrationError('sample times do not increase')
    rest = _rest_length(t, readings['gyro'], (readings['front'], readings['rear']))
    moving = slice(rest, None)
    bias = readings['gyro'][:rest].mean(axis=0)
    rates = readings['gyro'] - bias
    if len(t) - rest < 10:
        raise MountingCalibrationError('no pitching after the rest: pitch the body back and '
                                       'forth about y_b')
    _, singular, vt = np.linalg.svd(rates[moving], full_matrices=False)
    if singular[1] > MAX_OFF_AXIS * singular[0]:
        raise MountingCalibrationError(
            f'the rate is not about one axis (off-axis {singular[1] / singular[0]:.2f} of it): '
            'pitch only, do not roll or yaw the body')
    axis = vt[0]
    omega = rates @ axis
    beta = np.concatenate(([0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))))
    pitch_rms = float(np.sqrt(np.mean(beta[moving] ** 2)))
    if pitch_rms < MIN_PITCH_RMS:
        raise MountingCalibrationError(
            f'pitching too small: {math.degrees(pitch_rms):.2f} deg RMS, pitch the body by at '
            f'least {math.degrees(MIN_PITCH_RMS):.0f} deg RMS back and forth')
    omega_dot = np.gradient(omega, t)
    up = {name: _unit(readings[name][:rest].mean(axis=0)) for name in ('front', 'rear')}
    # zeta1_z = -d omega_dot: which way the gyro axis points (forward pitch is +omega).
    zeta1_z = readings['front'] @ up['front'] - readings['rear'] @ up['rear']
    sign = _correlation_sign(-zeta1_z[moving] / baseline, omega_dot[moving],
                             'angular acceleration (front - rear along z_b)')
    axis, omega, omega_dot, beta = sign * axis, sign * omega, sign * omega_dot, sign * beta
    rotations = {}
    for name, offset in (('front', 0.5 * baseline), ('rear', -0.5 * baseline)):
        f = readings[name]
        _, singular, vt = np.linalg.svd(f, full_matrices=False)
        normal = vt[2] - np.dot(vt[2], up[name]) * up[name]
        forward = np.cross(_unit(normal), up[name])
        expected_x = -gravity * np.sin(beta) + distance * omega_dot - offset * omega ** 2
        forward *= _correlation_sign(f[moving] @ forward, expected_x[moving],
                                     f'{name} accelerometer pitching')
        left = np.cross(up[name], forward)
        rotations[name] = wahba(np.eye(3)[1:], np.array([left, up[name]]), [1.0, 1.0])
    if gyro_in is None:
        rotations['gyro'] = _least_rotation(axis, np.array([0.0, 1.0, 0.0]))
    else:
        rotations['gyro'] = rotations[gyro_in]
        error = rotation_angle(_least_rotation(rotations['gyro'] @ axis, np.eye(3)[1]))
        if error > GYRO_AXIS_TOLERANCE:
            raise MountingCalibrationError(
                f"gyro axis {math.degrees(error):.2f} deg off the {gyro_in} IMU's y_b: the "
                f'gyro is not mounted in the {gyro_in} IMU')
    return MountingCalibration(
        **{f'{name}_rotation': rpy_from_matrix(matrix) for name, matrix in rotations.items()},
        rest_samples=rest, pitch_rms=pitch_rms, gyro_bias=bias.tolist(),
        pitch_rate_bias=float((rotations['gyro'] @ bias)[1]))
