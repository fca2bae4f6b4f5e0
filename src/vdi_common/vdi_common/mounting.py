"""
How a sensor frame sits in vdi_body: the `*_rotation` parameters and their math (numpy only).

A rotation is [roll, pitch, yaw] in rad, the sensor frame's orientation in vdi_body, REP-103
fixed axes X-Y-Z: R = Rz(yaw) Ry(pitch) Rx(roll). A reading v_sensor is v_body = R v_sensor and a
covariance Sigma_body = R Sigma_sensor R^T. Any angles are a valid rotation, pitch +-90 deg
included (gimbal lock only makes roll and yaw share an axis there; `rpy_from_matrix` then gives
roll 0). The sim (which rotates its readings into the sensor frames) and the estimator (which
rotates them back) both use this module, so neither depends on the other.
"""

import math

import numpy as np

from vdi_common.schema import Parameter

IDENTITY_RPY = [0.0, 0.0, 0.0]
MOUNTED_SENSORS = ('front', 'rear', 'gyro')


# The third accelerometer of two-axis sensing (vdi-model.md section 9).
LEFT_SENSOR = 'left'


def mounting_parameters(read_only):
    """Return the Parameter rows front_rotation, rear_rotation, gyro_rotation, left_rotation."""
    return tuple(Parameter(
        f'{sensor}_rotation', list(IDENTITY_RPY),
        f'rad [roll, pitch, yaw]: orientation of vdi_{sensor} in vdi_body (R = Rz Ry Rx, '
        'v_body = R v_sensor)' + (' (two axes)' if sensor == LEFT_SENSOR else ''),
        low=-math.pi, high=math.pi, length=3, read_only=read_only)
        for sensor in (*MOUNTED_SENSORS, LEFT_SENSOR))


def rotation_matrix(rpy):
    """Return R = Rz(yaw) Ry(pitch) Rx(roll) of [roll, pitch, yaw] (rad) as a (3, 3) array."""
    roll, pitch, yaw = (float(a) for a in rpy)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr]])


def rpy_from_matrix(matrix):
    """Return [roll, pitch, yaw] (rad, each in [-pi, pi]) of a rotation matrix."""
    m = np.asarray(matrix, dtype=float)
    pitch = math.atan2(-m[2, 0], math.hypot(m[0, 0], m[1, 0]))
    if math.hypot(m[0, 0], m[1, 0]) > 1e-9:
        return [math.atan2(m[2, 1], m[2, 2]), pitch, math.atan2(m[1, 0], m[0, 0])]
    # Gimbal lock: only yaw - roll (pitch +90 deg) or yaw + roll (-90 deg) is defined.
    return [0.0, pitch, math.atan2(-m[0, 1], m[1, 1])]


def rotation_angle(matrix):
    """Return the angle (rad, in [0, pi]) of a rotation matrix."""
    return math.acos(min(1.0, max(-1.0, 0.5 * (float(np.trace(matrix)) - 1.0))))


def rotate_covariance(matrix, covariance):
    """Return R Sigma R^T of a (3, 3) covariance."""
    m = np.asarray(matrix, dtype=float)
    return m @ np.asarray(covariance, dtype=float).reshape(3, 3) @ m.T


class Mounting:
    """
    One sensor's rotation into vdi_body, applied with plain float arithmetic (a few us a call).

    `identity` is True for [0, 0, 0]: callers skip the rotation then, so readings pass bit for
    bit.
    """

    def __init__(self, rpy=IDENTITY_RPY):
        """Take [roll, pitch, yaw] in rad."""
        self.rpy = [float(a) for a in rpy]
        self.identity = not any(self.rpy)
        self.matrix = rotation_matrix(self.rpy)
        self._rows = tuple(tuple(row) for row in self.matrix.tolist())

    def to_body(self, v):
        """Return R v of a sensor-frame vector [x, y, z], as a tuple."""
        x, y, z = v
        return tuple(a * x + b * y + c * z for a, b, c in self._rows)

    def to_sensor(self, v):
        """Return R^T v of a body-frame vector [x, y, z], as a tuple."""
        x, y, z = v
        (a, b, c), (d, e, f), (g, h, i) = self._rows
        return (a * x + d * y + g * z, b * x + e * y + h * z, c * x + f * y + i * z)

    def covariance_to_body(self, covariance):
        """Return R Sigma R^T of a row-major 3x3 covariance (9 values), row-major, as a tuple."""
        rows = self._rows
        s = (covariance[0:3], covariance[3:6], covariance[6:9])
        # (R S)_ij, then (R S R^T)_ik = sum_j (R S)_ij R_kj.
        rs = [[sum(r[j] * s[j][col] for j in range(3)) for col in range(3)] for r in rows]
        return tuple(sum(a[j] * r[j] for j in range(3)) for a in rs for r in rows)
