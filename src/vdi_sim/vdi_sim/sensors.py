"""
VDI sensor set: two accelerometers and a gyro on the body (vdi-model.md section 2).

The accelerometers sit at P +- (d/2) x_b, P at distance l along z_b; they report specific force
(+g up at rest) in body axes, x forward, y left (pitch axis), z along the body. The gyro reports
the body rate (0, omega, 0) in body axes. `SensorSimulator` publishes each reading in its sensor
frame, rotated by the mounting (vdi_common.mounting).
"""

from dataclasses import dataclass
import math

import numpy as np
from vdi_common.mounting import MOUNTED_SENSORS, Mounting

DEFAULT_ACCEL_NOISE_DENSITY = 1.57e-3  # m/s^2/sqrt(Hz), ADXL213 160 ug/sqrt(Hz)
DEFAULT_GYRO_NOISE_DENSITY = 2.62e-4  # rad/s/sqrt(Hz), ADXRS450 0.015 deg/s/sqrt(Hz)
# The mounted sensors of the two-axis set (vdi_left: a third accelerometer, section 9).
TWO_AXIS_SENSORS = ('front', 'rear', 'left', 'gyro')


@dataclass(frozen=True)
class Geometry:
    """Where the accelerometers are: l = sensor_distance from O, d = sensor_baseline apart."""

    sensor_distance: float = 2.0
    sensor_baseline: float = 0.25

    def __post_init__(self):
        for name in ('sensor_distance', 'sensor_baseline'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')


def specific_forces(geometry, gravity, beta, omega, omega_dot, a_h, a_z):
    """
    Return (front, rear): body-frame specific force [x, y, z] of each accelerometer in m/s^2.

    For the accelerometer at offset s along x_b (front +d/2, rear -d/2)::

        f_x = -g~ sin(theta) + l omega_dot - s omega^2
        f_z =  g~ cos(theta) - s omega_dot - l omega^2,   f_y = 0

    with g~ sin(theta) = (g + a_z) sin(beta) - a_h cos(beta) and
    g~ cos(theta) = (g + a_z) cos(beta) + a_h sin(beta): the base's specific force
    (a_h, 0, g + a_z) in body axes. The inputs broadcast; the outputs have shape (..., 3).
    """
    beta, omega, omega_dot, a_h, a_z = np.broadcast_arrays(
        *(np.asarray(value, dtype=float) for value in (beta, omega, omega_dot, a_h, a_z)))
    sin_b = np.sin(beta)
    cos_b = np.cos(beta)
    vertical = gravity + a_z
    omega_sq = omega * omega
    distance = geometry.sensor_distance
    offset = 0.5 * geometry.sensor_baseline
    centre_x = a_h * cos_b - vertical * sin_b + distance * omega_dot
    centre_z = a_h * sin_b + vertical * cos_b - distance * omega_sq
    zero = np.zeros_like(centre_x)
    front = np.stack((centre_x - offset * omega_sq, zero, centre_z - offset * omega_dot), axis=-1)
    rear = np.stack((centre_x + offset * omega_sq, zero, centre_z + offset * omega_dot), axis=-1)
    return front, rear


def white_noise_sigma(noise_density, rate_hz):
    """Return the per-sample sigma rho sqrt(f_s / 2) of white noise of density rho at f_s."""
    return noise_density * math.sqrt(0.5 * rate_hz)


def _check_noise_parameters(gravity, rate_hz, accel_noise_density, gyro_noise_density):
    for name, value in (('gravity', gravity), ('rate_hz', rate_hz)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f'{name} must be finite and > 0, got {value!r}')
    for name, value in (('accel_noise_density', accel_noise_density),
                        ('gyro_noise_density', gyro_noise_density)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'{name} must be finite and >= 0, got {value!r}')


@dataclass(frozen=True)
class Readings:
    """One sample of the sensor set; variances are per axis (sigma^2)."""

    front: np.ndarray  # (3,) m/s^2, in vdi_front
    rear: np.ndarray  # (3,) m/s^2, in vdi_rear
    gyro: np.ndarray  # (3,) rad/s, in vdi_gyro (pitch rate in [1] when mounted unrotated)
    accel_variance: float  # (m/s^2)^2, every axis (isotropic: the same in any frame)
    gyro_variance: float  # (rad/s)^2


class SensorSimulator:
    """
    Noisy readings of the sensor set from the plant's truth.

    Noise is white Gaussian with per-sample sigma = rho sqrt(rate_hz / 2) on each of the six
    accelerometer axes and the three gyro axes; gyro_bias is added to the pitch rate (y). One
    draw of 9 normals per sample (front xyz, rear xyz, gyro xyz) from
    np.random.default_rng(seed): the same seed gives bit-identical streams.

    rotations: {'front' | 'rear' | 'gyro': [roll, pitch, yaw]}, the sensor frames in vdi_body
    (missing: unrotated). A reading is v_sensor = R^T (v_body + n) with n the draws above: as the
    noise is white, isotropic and Gaussian, R^T n has exactly the distribution of independent
    noise on each sensor axis, and a rotated run shares its noise realization with the unrotated
    run of the same seed, so the two can be compared sample for sample. Unrotated sensors skip
    the product: their readings are bit-identical to a simulator without rotations.
    """

    def __init__(self, geometry=None, gravity=9.81, rate_hz=100.0,
                 accel_noise_density=DEFAULT_ACCEL_NOISE_DENSITY,
                 gyro_noise_density=DEFAULT_GYRO_NOISE_DENSITY, gyro_bias=0.0, seed=0,
                 rotations=None):
        """Validate the parameters and seed the generator; raise ValueError naming a bad one."""
        self.geometry = Geometry() if geometry is None else geometry
        _check_noise_parameters(gravity, rate_hz, accel_noise_density, gyro_noise_density)
        if not math.isfinite(gyro_bias):
            raise ValueError(f'gyro_bias must be finite, got {gyro_bias!r}')
        self.gravity = float(gravity)
        self.rate_hz = float(rate_hz)
        self.gyro_bias = float(gyro_bias)
        self.accel_sigma = white_noise_sigma(accel_noise_density, rate_hz)
        self.gyro_sigma = white_noise_sigma(gyro_noise_density, rate_hz)
        self._rng = np.random.default_rng(seed)
        self._sigmas = np.repeat((self.accel_sigma, self.gyro_sigma), (6, 3))
        rotations = rotations or {}
        unknown = set(rotations) - set(MOUNTED_SENSORS)
        if unknown:
            raise ValueError(f'rotations of unknown sensors {sorted(unknown)}')
        self.mountings = {sensor: Mounting(rotations.get(sensor, (0.0, 0.0, 0.0)))
                          for sensor in MOUNTED_SENSORS}
        # R^T of the rotated sensors: v_sensor = v_body @ R.
        self._to_sensor = {sensor: mounting.matrix for sensor, mounting in self.mountings.items()
                           if not mounting.identity}

    def sample(self, truth) -> Readings:
        """Return the readings for a PlantTruth (its beta, omega, omega_dot and base motion)."""
        front, rear = specific_forces(self.geometry, self.gravity, truth.beta, truth.omega,
                                      truth.omega_dot, truth.base_acceleration,
                                      truth.base_vertical_acceleration)
        noise = self._sigmas * self._rng.standard_normal(9)
        gyro = np.array((0.0, truth.omega + self.gyro_bias, 0.0))
        body = {'front': front + noise[0:3], 'rear': rear + noise[3:6], 'gyro': gyro + noise[6:9]}
        for sensor, matrix in self._to_sensor.items():
            body[sensor] = body[sensor] @ matrix
        return Readings(**body, accel_variance=self.accel_sigma ** 2,
                        gyro_variance=self.gyro_sigma ** 2)


@dataclass(frozen=True)
class TwoAxisReadings:
    """One sample of the two-axis sensor set (vdi-model.md section 9); variances per axis."""

    front: np.ndarray  # (3,) m/s^2
    rear: np.ndarray  # (3,) m/s^2
    left: np.ndarray  # (3,) m/s^2
    gyro: np.ndarray  # (3,) rad/s
    accel_variance: float  # (m/s^2)^2
    gyro_variance: float  # (rad/s)^2


class TwoAxisSensorNoise:
    """
    The datasheet noise of SensorSimulator added to clean two-axis readings (e.g. MuJoCo's).

    White Gaussian, sigma = rho sqrt(rate_hz / 2) on each of the nine accelerometer axes and the
    three gyro axes, gyro_bias ([x, y, z] rad/s) added to the gyro. One draw of 12 normals per
    sample (front xyz, rear xyz, left xyz, gyro xyz) from np.random.default_rng(seed).

    rotations: {sensor of TWO_AXIS_SENSORS: [roll, pitch, yaw]}, the sensor frames in vdi_body
    (missing: unrotated); readings are returned as v_sensor = R^T (v_body + n), as
    SensorSimulator does.
    """

    def __init__(self, rate_hz=100.0, accel_noise_density=DEFAULT_ACCEL_NOISE_DENSITY,
                 gyro_noise_density=DEFAULT_GYRO_NOISE_DENSITY, gyro_bias=(0.0, 0.0, 0.0),
                 seed=0, rotations=None):
        """Validate the parameters and seed the generator; raise ValueError naming a bad one."""
        _check_noise_parameters(1.0, rate_hz, accel_noise_density, gyro_noise_density)
        rotations = rotations or {}
        unknown = set(rotations) - set(TWO_AXIS_SENSORS)
        if unknown:
            raise ValueError(f'rotations of unknown sensors {sorted(unknown)}')
        # R^T of the rotated sensors: v_sensor = v_body @ R.
        self._to_sensor = {sensor: Mounting(rpy).matrix for sensor, rpy in rotations.items()
                           if not Mounting(rpy).identity}
        self.gyro_bias = np.array(gyro_bias, dtype=float).reshape(-1)
        if self.gyro_bias.shape != (3,) or not np.all(np.isfinite(self.gyro_bias)):
            raise ValueError(f'gyro_bias must be three finite values, got {gyro_bias!r}')
        self.accel_sigma = white_noise_sigma(accel_noise_density, rate_hz)
        self.gyro_sigma = white_noise_sigma(gyro_noise_density, rate_hz)
        self._rng = np.random.default_rng(seed)
        self._sigmas = np.repeat((self.accel_sigma, self.gyro_sigma), (9, 3))

    def sample(self, front, rear, left, gyro) -> TwoAxisReadings:
        """Return the noisy readings, in the sensor frames, of clean body-frame [x, y, z] ones."""
        noise = self._sigmas * self._rng.standard_normal(12)
        body = {'front': np.asarray(front, dtype=float) + noise[0:3],
                'rear': np.asarray(rear, dtype=float) + noise[3:6],
                'left': np.asarray(left, dtype=float) + noise[6:9],
                'gyro': np.asarray(gyro, dtype=float) + self.gyro_bias + noise[9:12]}
        for sensor, matrix in self._to_sensor.items():
            body[sensor] = body[sensor] @ matrix
        return TwoAxisReadings(**body, accel_variance=self.accel_sigma ** 2,
                               gyro_variance=self.gyro_sigma ** 2)
