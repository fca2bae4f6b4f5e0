"""
Calibration at rest (no rclpy): the samples of one calibration and the biases they give.

The estimator node's calibration services collect synchronized sets into a `RestCalibration`
and store its result as parameters. The body counts as moving when the standard deviation of a
channel exceeds REST_NOISE_SIGMAS times its reported noise plus a tolerance; the calibration is
then refused.
"""

import math

import numpy as np

REST_NOISE_SIGMAS = 3.0   # at rest a channel's std stays within this many reported sigmas
MIN_CALIBRATION_SAMPLES = 10


class RestCalibration:
    """The samples of one calibration at rest, and the biases they give."""

    def __init__(self, kind, duration):
        """Collect for duration s of sample stamps; kind is 'gyro' or 'accelerometers'."""
        self.kind = kind
        self.duration = duration
        self._first = None
        self.span = 0.0
        self.rows = []   # front x, y, z, rear x, y, z, gyro rate (NaN if none)
        self.noise = []  # the reported variances of the same channels

    def add(self, stamp, front, rear, gyro):
        """Add one set (readings, variances); return True once duration s are covered."""
        (front_reading, front_variance), (rear_reading, rear_variance) = front, rear
        rate, rate_variance = gyro if gyro is not None else (math.nan, math.nan)
        row = (*front_reading, *rear_reading, rate)
        if not all(math.isfinite(value) for value in row[:6]):
            return False
        if self._first is None:
            self._first = stamp
        self.rows.append(row)
        self.noise.append((*front_variance, *rear_variance, rate_variance))
        self.span = stamp - self._first
        return self.span >= self.duration

    def result(self, complete, gyro_tolerance, accel_tolerance):
        """Return (success, message, {name: value}); complete: duration s were collected."""
        rows = np.array(self.rows, dtype=float).reshape(-1, 7)
        noise = np.array(self.noise, dtype=float).reshape(-1, 7)
        if self.kind == 'gyro':
            with_gyro = np.isfinite(rows[:, 6])
            rows, noise = rows[with_gyro], noise[with_gyro]
            if len(rows) < MIN_CALIBRATION_SAMPLES:
                return False, (f'no gyro data: {len(rows)} sets with a gyro sample in '
                               f'{self.span:.2f} s of samples'), {}
        elif len(rows) < MIN_CALIBRATION_SAMPLES:
            return False, (f'no data: {len(rows)} synchronized sets in {self.span:.2f} s '
                           '(are both accelerometers publishing?)'), {}
        if not complete:
            return False, (f'timed out with {self.span:.2f} s of the {self.duration} s of '
                           f'samples ({len(rows)} sets)'), {}
        moving = motion(rows, noise, gyro_tolerance, accel_tolerance)
        if moving:
            return False, f'body moving, calibrate at rest: {moving}', {}
        mean = rows.mean(axis=0)
        if self.kind == 'gyro':
            bias = float(mean[6])
            return True, (f'gyro_bias = {bias:.6g} rad/s from {len(rows)} samples over '
                          f'{self.span:.2f} s'), {'gyro_bias': bias}
        return True, f'{len(rows)} samples over {self.span:.2f} s', {
            'difference': mean[0:3] - mean[3:6]}


def motion(rows, noise, gyro_tolerance, accel_tolerance):
    """Return which channel moved (std above 3 sigma of its noise plus tolerance), or ''."""
    names = ('front x', 'front y', 'front z', 'rear x', 'rear y', 'rear z', 'gyro')
    for name, column, variances in zip(names, rows.T, noise.T):
        known = np.isfinite(column)
        if known.sum() < 2:
            continue   # no gyro in the sets of an accelerometer calibration
        sigma = math.sqrt(max(float(np.mean(variances[known])), 0.0))
        allowed = REST_NOISE_SIGMAS * sigma + (gyro_tolerance if name == 'gyro'
                                               else accel_tolerance)
        std = float(np.std(column[known]))
        if std > allowed:
            return f'{name} std {std:.4g} > {allowed:.4g} allowed'
    return ''
