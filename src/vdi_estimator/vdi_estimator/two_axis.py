"""
Two-axis closed form (vdi-model.md section 9): roll and pitch of the body to the DEA.

Sensors, body frame: FRONT and REAR accelerometers at P +- (d/2) x_b, LEFT at P + w y_b, P at l
along z_b, and a 3-axis gyro ω (bias subtracted). With f_P = (f_F + f_R)/2, ζ1 = f_F − f_R,
ζ3 = f_L − f_P and k = l/d, k_w = l/w, the specific force at the base O is

    f_O,x = f_P,x + k ζ1z − 2 l ω_x ω_z          (ω̇_y = −ζ1z/d + ω_x ω_z)
    f_O,y = f_P,y + k_w ζ3z − 2 l ω_y ω_z        (ω̇_x = ζ3z/w − ω_y ω_z)
    f_O,z = f_P,z + l (ω_x² + ω_y²)

g̃ = |f_O|, u = f_O / g̃ (the DEA in vdi_body), roll = atan2(u_y, u_z),
pitch = atan2(−u_x, hypot(u_y, u_z)). The rates are the time derivatives of these angles for a
steady DEA (u̇ = u × ω), the two-axis form of the planar θ̇ = ω:

    roll_rate  = ω_x − u_x (u_y ω_y + u_z ω_z) / (u_y² + u_z²)
    pitch_rate = (u_z ω_y − u_y ω_z) / hypot(u_y, u_z)

In planar motion (ω = (0, ω, 0), no y readings) this is section 3 with the gyro centripetal term.

Without a usable LEFT reading, ω̇_x is the least-squares slope of the gyro's ω_x over the last
`rate_window` samples: f_O,y = f_P,y + l ω̇_x − l ω_y ω_z, status DEGRADED. With fewer than two
gyro samples there is no slope: INVALID. The default window is 2, the backward difference, and
not a smoother one: a balancing torque is held between samples, so the last interval's mean ω̇_x
is the one under the torque now acting, while a longer window mixes in earlier torques. That lag
is fed back: a roll error δr makes the controller's gravity term change the torque by about
m r_C g̃ δr, hence ω̇_x by m r_C g̃ δr / I_O, and a lagged ω̇_x returns (l / g̃) times that change
as a new roll error: loop gain l m r_C / I_O = 1.36 for the default plant, > 1. (Closed loop from
roll 6°, pitch 8°, datasheet noise, 100 Hz: window 2 balances, window 3 and 5 do not.) The price
is noise: σ(ω̇_x) = √2 σ_g / dt, about 3° RMS of roll at 100 Hz against 0.64° with LEFT.

Covariance: first order, independent white noise on every accelerometer and gyro axis; the
Jacobian of (roll, pitch) in f_O times the Jacobian of f_O in the readings (with the slope's
earlier gyro samples as an extra term on f_O,y).

Validity (INVALID, first reason wins): non-finite FRONT/REAR or gyro reading, invalid variance,
g̃ < min_g_tilde (free fall), no roll acceleration at all. The two-axis form needs all three gyro
axes for its centripetal terms, so a missing gyro is INVALID here (the planar form integrates).
"""

from collections import deque
from dataclasses import dataclass
import math

import numpy as np

from vdi_estimator.estimate import geometry_lengths
from vdi_estimator.estimate import MSG_BAD_VARIANCE
from vdi_estimator.estimate import MSG_FREE_FALL
from vdi_estimator.estimate import MSG_NONFINITE_ACCEL
from vdi_estimator.estimate import MSG_NONFINITE_GYRO
from vdi_estimator.estimate import STATUS_DEGRADED
from vdi_estimator.estimate import STATUS_INVALID
from vdi_estimator.estimate import STATUS_OK

MSG_NO_LEFT = 'no LEFT accelerometer: roll acceleration from the gyro derivative (noisier, lagged)'
MSG_NO_ROLL_ACCELERATION = ('no LEFT accelerometer and fewer than two gyro samples: roll '
                            'acceleration unknown')
DEFAULT_LEFT_OFFSET = 0.25
DEFAULT_RATE_WINDOW = 2

_NAN3 = (math.nan,) * 3
_NAN4 = (math.nan,) * 4


@dataclass(frozen=True, slots=True)
class TwoAxisEstimate:
    """
    One two-axis estimate: the fields of vdi_msgs/TwoAxisInclination (status text: `message`).

    dea is an (x, y, z) tuple under the message's own field name, so a FieldMap converts every
    other field by name and only the Vector3 needs a line of its own; covariance is the
    row-major [roll, pitch] 2x2 (4-tuple), as in the message.
    """

    status: int
    message: str
    dea: tuple
    roll: float
    pitch: float
    roll_rate: float
    pitch_rate: float
    g_tilde: float
    covariance: tuple


def dea_angles(u):
    """Return (roll, pitch) of the body to the DEA unit vector u = (u_x, u_y, u_z) in vdi_body."""
    return math.atan2(u[1], u[2]), math.atan2(-u[0], math.hypot(u[1], u[2]))


def dea_angle_rates(u, omega):
    """Return (roll_rate, pitch_rate) for a steady DEA u and body rate omega (body frame)."""
    ux, uy, uz = u
    wx, wy, wz = omega
    h2 = uy * uy + uz * uz
    return wx - ux * (uy * wy + uz * wz) / h2, (uz * wy - uy * wz) / math.sqrt(h2)


def _angle_jacobian(f):
    """Return the 2x3 Jacobian of (roll, pitch) in the (unnormalized) f_O."""
    fx, fy, fz = f
    h2 = fy * fy + fz * fz
    h = math.sqrt(h2)
    n2 = h2 + fx * fx
    return np.array([[0.0, fz / h2, -fy / h2],
                     [-h / n2, fx * fy / (h * n2), fx * fz / (h * n2)]])


def _variances(name, value, shape):
    """Return value broadcast to shape as floats; None if any is negative or non-finite."""
    try:
        array = np.broadcast_to(np.asarray(value, dtype=float), shape)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must broadcast to {shape}, got {value!r}') from None
    return array if np.all(np.isfinite(array)) and np.all(array >= 0.0) else None


class TwoAxisClosedForm:
    """Closed-form roll, pitch to the DEA from FRONT, REAR, LEFT and a 3-axis gyro."""

    def __init__(self, geometry, left_offset=DEFAULT_LEFT_OFFSET, min_g_tilde=2.0,
                 gyro_bias=(0.0, 0.0, 0.0), rate_window=DEFAULT_RATE_WINDOW):
        """
        Check and store the geometry; raise ValueError naming a bad parameter.

        geometry: `sensor_distance` (l) and `sensor_baseline` (d), or an (l, d) pair;
        left_offset: w, m; gyro_bias: [x, y, z] rad/s; rate_window: gyro samples (>= 2) of the
        roll-acceleration slope used without LEFT.
        """
        self._distance, self._baseline = geometry_lengths(geometry)
        for name, value in (('left_offset', left_offset), ('min_g_tilde', min_g_tilde)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be finite and > 0, got {value!r}')
        if isinstance(rate_window, bool) or not isinstance(rate_window, int) or rate_window < 2:
            raise ValueError(f'rate_window must be an integer >= 2, got {rate_window!r}')
        self._left_offset = float(left_offset)
        self._min_g_tilde = float(min_g_tilde)
        self._rate_window = rate_window
        self.set_gyro_bias(gyro_bias)
        self.reset()

    @property
    def gyro_bias(self):
        """Gyro bias [x, y, z] subtracted from the rates, rad/s."""
        return self._gyro_bias

    def set_gyro_bias(self, bias):
        """Set the gyro bias [x, y, z] (rad/s)."""
        triple = tuple(float(b) for b in bias)
        if len(triple) != 3 or not all(math.isfinite(b) for b in triple):
            raise ValueError(f'gyro_bias must be three finite values [x, y, z], got {bias!r}')
        self._gyro_bias = triple

    def reset(self):
        """Forget the gyro history of the roll-acceleration slope."""
        self._history = deque(maxlen=self._rate_window)

    def update(self, t, front, rear, left, gyro, accel_variance, gyro_variance):
        """
        Return the TwoAxisEstimate of one sample set taken at time t (s).

        front, rear, left: body-frame specific forces [x, y, z], m/s² (left None when there is
        no LEFT reading); gyro: [x, y, z] rad/s. accel_variance: scalar, per axis [x, y, z] or
        per sensor [[front], [rear], [left]]; gyro_variance: scalar or per axis. Never raises on
        the values of a reading.
        """
        front = np.asarray(front, dtype=float)
        rear = np.asarray(rear, dtype=float)
        omega = np.asarray(gyro, dtype=float) - self._gyro_bias
        accel_var = _variances('accel_variance', accel_variance, (3, 3))
        gyro_var = _variances('gyro_variance', gyro_variance, (3,))
        has_left = left is not None and bool(np.all(np.isfinite(left)))
        slope = self._roll_acceleration_slope(float(t), omega[0],
                                              math.nan if gyro_var is None else gyro_var[0])
        if not np.all(np.isfinite(np.concatenate((front, rear)))):
            return self._invalid(MSG_NONFINITE_ACCEL)
        if not np.all(np.isfinite(omega)):
            return self._invalid(MSG_NONFINITE_GYRO)
        if accel_var is None or gyro_var is None:
            return self._invalid(MSG_BAD_VARIANCE)
        if not has_left and slope is None:
            return self._invalid(MSG_NO_ROLL_ACCELERATION)
        f_o, jacobian, extra_y = self._base_specific_force(
            front, rear, np.asarray(left, dtype=float) if has_left else None, omega, slope)
        g_tilde = float(np.linalg.norm(f_o))
        if not g_tilde >= self._min_g_tilde:
            return TwoAxisEstimate(STATUS_INVALID, MSG_FREE_FALL, _NAN3, math.nan, math.nan,
                                   math.nan, math.nan, g_tilde, _NAN4)
        u = tuple(float(c) for c in f_o / g_tilde)
        roll, pitch = dea_angles(u)
        roll_rate, pitch_rate = dea_angle_rates(u, omega)
        variances = np.concatenate((accel_var.ravel(), gyro_var))
        cov_f = (jacobian * variances) @ jacobian.T
        cov_f[1, 1] += extra_y
        angles = _angle_jacobian(f_o)
        covariance = tuple(float(c) for c in (angles @ cov_f @ angles.T).ravel())
        status, message = (STATUS_OK, '') if has_left else (STATUS_DEGRADED, MSG_NO_LEFT)
        return TwoAxisEstimate(status, message, u, roll, pitch, float(roll_rate),
                               float(pitch_rate), g_tilde, covariance)

    def _invalid(self, message):
        return TwoAxisEstimate(STATUS_INVALID, message, _NAN3, math.nan, math.nan, math.nan,
                               math.nan, math.nan, _NAN4)

    def _roll_acceleration_slope(self, t, omega_x, variance_x):
        """
        Record the sample; return (ω̇_x, ∂ω̇_x/∂ω_x now, variance from earlier samples) or None.

        The least-squares slope over the window; a time that does not increase or a non-finite
        sample restarts the window.
        """
        history = self._history
        if history and not t > history[-1][0] or not math.isfinite(omega_x + variance_x):
            history.clear()
        if math.isfinite(omega_x + variance_x):
            history.append((t, omega_x, variance_x))
        if len(history) < 2:
            return None
        times = np.array([h[0] for h in history])
        centred = times - times.mean()
        weights = centred / (centred @ centred)
        rates = np.array([h[1] for h in history])
        earlier = np.array([h[2] for h in history])[:-1]
        return float(weights @ rates), float(weights[-1]), float(weights[:-1] ** 2 @ earlier)

    def _base_specific_force(self, front, rear, left, omega, slope):
        """Return f_O, its 3x12 Jacobian in [front, rear, left, gyro] and extra var f_O,y."""
        distance = self._distance
        lever = distance / self._baseline
        wx, wy, wz = omega
        centre = 0.5 * (front + rear)
        z1z = front[2] - rear[2]
        jacobian = np.zeros((3, 12))
        # f_O,x and f_O,z: the same with and without LEFT.
        fx = centre[0] + lever * z1z - 2.0 * distance * wx * wz
        jacobian[0, [0, 3, 2, 5, 9, 11]] = (0.5, 0.5, lever, -lever, -2.0 * distance * wz,
                                            -2.0 * distance * wx)
        fz = centre[2] + distance * (wx * wx + wy * wy)
        jacobian[2, [2, 5, 9, 10]] = (0.5, 0.5, 2.0 * distance * wx, 2.0 * distance * wy)
        jacobian[1, [1, 4]] = 0.5
        if left is not None:
            left_lever = distance / self._left_offset
            fy = centre[1] + left_lever * (left[2] - centre[2]) - 2.0 * distance * wy * wz
            jacobian[1, [8, 2, 5, 10, 11]] = (left_lever, -0.5 * left_lever, -0.5 * left_lever,
                                              -2.0 * distance * wz, -2.0 * distance * wy)
            extra_y = 0.0
        else:
            rate, gain_now, variance_earlier = slope
            fy = centre[1] + distance * rate - distance * wy * wz
            jacobian[1, [9, 10, 11]] = (distance * gain_now, -distance * wz, -distance * wy)
            extra_y = distance * distance * variance_earlier
        return np.array((fx, fy, fz)), jacobian, extra_y
