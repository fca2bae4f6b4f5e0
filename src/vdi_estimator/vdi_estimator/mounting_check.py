"""
Is the configured mounting right? Rigid-body consistency of the VDI readings (numpy-free).

After the rotations into vdi_body the readings of a rigid body pitching about y_b must satisfy,
whatever the base does (these are kinematics of the body alone, so base acceleration, heave and
ship motion cannot violate them):

- gyro: the rate is about y_b, omega_x = omega_z = 0 (gyro_off_axis);
- accelerometer pair: zeta1 = f_front - f_rear = (-d omega^2, 0, -d omega_dot), so
  zeta1_x + d omega_g^2 = 0 (centripetal), and it does not follow zeta1_z (pair_pitch: both
  accelerometers turned alike about y_b by alpha make it -tan(alpha) zeta1_z, and theta is off by
  alpha), zeta1_y = 0 (lateral), and the change of omega_g over
  a block of BLOCK s goes with the integral of -zeta1_z / d (angular_acceleration: the slope of
  one on the other over the window is 1, a reversed sign makes it -1);
- the pair's mean specific force stays in the x_b-z_b plane, zeta2_y = 0 (sideways: the
  estimator's per-sample out-of-plane check over the window, with its floor, so that a mounting
  turned about x_b or z_b while upright is named as such);
- a body standing on its base: g_tilde cos(theta) = zeta2_z + l omega_g^2 > 0 (upright), which
  an IMU mounted upside down (roll or pitch 180 deg on every sensor) turns negative, the readings
  of a hanging pendulum that are otherwise consistent.

A sensor rotated but configured unrotated (or with a wrong rotation E = R_configured R_true^T)
breaks them: a gyro with E_yy < cos(GYRO_TOLERANCE) puts the pitch rate on x or z; one
accelerometer rotated relative to the other puts (E - I) f, about g sin(angle) for a tilt of the
rotation axis from the specific force, into zeta1; both rotated alike turn zeta1 itself (by a
pitch alpha: d omega_dot sin(alpha) into the centripetal residual; a yaw of 180 deg reverses
-d omega^2 and the angular acceleration, and theta's sign). `MountingMonitor` averages over
about WINDOW s (exponential means of time constant WINDOW / 2: a few float operations a set)
and fails a check while its mean square exceeds the noise (K_SIGMAS, from the reported variances
and the means' effective sample count) plus a floor for real-robot tolerances; each sample's
square is capped, so one spike cannot fail the mean. The first verdict comes after MIN_SAMPLES
sets (0.2 s at 100 Hz, 2 s at 10 Hz).

What it cannot catch: a gyro rotated about y_b alone (harmless: it measures the same rate); both
accelerometers rotated alike about y_b by an angle alpha below PAIR_PITCH_TOLERANCE, or while the
body's angular acceleration is too small for the slope (theta is then offset by alpha, exactly;
the slope's standard error is about 2 deg over 0.5 s of a 0.1 rad, 0.5 Hz sway, so there a turn
under about 17 deg may take longer than 1 s), or alike about the
specific force (z_b when upright) while the body hardly moves; a rotation of
less than about ACCEL_PAIR_FLOOR / g = 1 deg between the accelerometers; anything on a body that
does not move at all (nothing then tells a rotation from a tilt). `calibrate_mounting`
(mounting_calibration.py) is what removes these.
"""

import math

from vdi_estimator.estimate import geometry_lengths, OUT_OF_PLANE_FLOOR
from vdi_estimator.estimate import STATUS_DEGRADED, STATUS_INVALID

WINDOW = 0.5               # s: the means average about this span of samples ...
MIN_SAMPLES = 20           # ... and give no verdict on fewer sets than this
K_SIGMAS = 6.0             # noise margin of each statistic (false alarm < 1e-8 per test)
# g sin(1 deg): a 1 deg relative rotation of one accelerometer moves this much of g into zeta1,
# which the lever arm l/d turns into 1.4 m/s^2 of g_tilde (l/d = 8): worth flagging.
ACCEL_PAIR_FLOOR = 0.17    # m/s^2, RMS of the zeta1 residuals tolerated
# Both accelerometers turned alike about y_b offset theta by that angle: tolerated up to this
# (a 10 % error of d, with omega^2 following omega_dot, makes a slope of about 0.05).
PAIR_PITCH_TOLERANCE = math.radians(5.0)
GYRO_TOLERANCE = math.radians(10.0)   # off-axis share of the rate tolerated (1.5 % rate error)
GYRO_FLOOR = 0.02          # rad/s, RMS off-axis rate tolerated (a real body yaws and rolls a bit)
# A sample's square enters the means clipped at OUTLIER_CAP^2 times its limit: one spike (a shock,
# a glitch) cannot fail a mean, a wrong mounting (every sample off) still does.
OUTLIER_CAP = 3.0
# Angular acceleration: blocks of BLOCK s; per block a = change of omega_g, b = integral of
# -zeta1_z / d. A right mounting gives a = b (slope 1; the effort's steps between samples shift
# b by about a sample); the slope of a on b below -REVERSED_SLOPE is a reversed sign.
BLOCK = 0.05
REVERSED_SLOPE = 0.5
MIN_BLOCKS = 4
# Sets closer than this to the previous one used are skipped (their verdict is the previous
# one): above 200 Hz the statistics are no better for more samples, only dearer.
MIN_INTERVAL = 0.005      # s

# The constants of the statistics, evaluated once (a set costs a few float operations, a
# function call is as dear as several).
_K2 = K_SIGMAS * K_SIGMAS
_PAIR_LIMIT = ACCEL_PAIR_FLOOR * ACCEL_PAIR_FLOOR
_SIDE_LIMIT = OUT_OF_PLANE_FLOOR ** 2
_SIDE_NOISE = 0.25 * _K2
_GYRO_LIMIT = GYRO_FLOOR ** 2
_GYRO_SHARE = math.sin(GYRO_TOLERANCE) ** 2
_K_SQRT2 = K_SIGMAS * math.sqrt(2.0)
_PITCH_SLOPE = math.tan(PAIR_PITCH_TOLERANCE)

MSG_MOUNTING = 'mounting: readings inconsistent with the configured *_rotation'
CHECKS = ('centripetal', 'pair_pitch', 'lateral', 'sideways', 'gyro_off_axis',
          'angular_acceleration', 'upright')


class _Means:
    """
    Exponential means of a few quantities, time constant WINDOW / 2, from stamped samples.

    The first samples enter as a plain mean (no start-up bias); `weight_squares` is the sum of
    the squared weights, 1 / (effective sample count): the variance of a mean of white samples
    of variance v is v weight_squares.
    """

    def __init__(self, width, window):
        self._time_constant = 0.5 * window
        self._width = width
        self.reset()

    def reset(self):
        self.values = [0.0] * self._width
        self.count = 0
        self.weight_squares = 0.0
        self._t = None

    def add(self, t, row):
        self.count += 1
        gain = 1.0 / self.count
        last, self._t = self._t, t
        if last is not None and t > last:
            decayed = 1.0 - math.exp((last - t) / self._time_constant)
            if decayed > gain:   # max(gain, decayed)
                gain = decayed
        keep = 1.0 - gain
        self.weight_squares = keep * keep * self.weight_squares + gain * gain
        values = self.values
        i = 0
        for x in row:
            values[i] += gain * (x - values[i])
            i += 1


def _capped(square, limit):
    cap = OUTLIER_CAP * OUTLIER_CAP * limit
    return square if square < cap else cap


class MountingMonitor:
    """
    The consistency statistics of about the last WINDOW s and the checks they fail, if any.

    Feed every synchronized set to `update`, in time order. `details` describes the latest
    failure with its figures (for diagnostics; the failing names stay stable for the status).
    """

    def __init__(self, geometry, window=WINDOW):
        """Take the geometry ((l, d) or an object with them, as the estimators) and WINDOW."""
        self._l, self._d = geometry_lengths(geometry)
        # zeta1_y^2 (capped), its variance, zeta2_y^2 (capped), its variance
        self._lateral = _Means(4, window)
        # centripetal residual^2 (capped), its variance, off-axis rate^2 (capped), its variance,
        # total rate^2, g~ cos(theta), its variance
        self._gyro = _Means(7, window)
        self._blocks = _Means(3, window)       # a b, b^2, variance of a
        # centripetal residual r, zeta1_z, r zeta1_z, zeta1_z^2, variance of r
        self._pitch = _Means(5, window)
        self.reset()

    def reset(self):
        """Forget every sample (a restart, or a new mounting configuration)."""
        for means in (self._lateral, self._gyro, self._blocks, self._pitch):
            means.reset()
        self._block = None   # (start t, omega at start, its variance, integral so far)
        self._last = None    # (t, omega_dot) of the previous set with a gyro
        self._failure = None
        self._used = None    # t of the latest set used
        self._verdict_of_used = ()

    @property
    def details(self):
        """Return the latest failure with its figures, '' if none yet."""
        if self._failure is None:
            return ''
        (lateral, sideways), (centripetal, off, total, upright), slope, turn = self._failure
        words = {
            'lateral': f'front - rear lateral residual {lateral[0]:.3g} m/s^2 RMS > '
                       f'{lateral[1]:.3g}',
            'sideways': f'mean lateral specific force {sideways[0]:.3g} m/s^2 RMS > '
                        f'{sideways[1]:.3g}',
            'pair_pitch': f'front - rear pair turned about y_b by about {turn:.1f} deg',
            'centripetal': f'front - rear centripetal residual {centripetal[0]:.3g} m/s^2 RMS > '
                           f'{centripetal[1]:.3g}',
            'gyro_off_axis': f'gyro off-axis rate {off[0]:.3g} rad/s RMS of {total:.3g} > '
                             f'{off[1]:.3g}',
            'upright': f'g_tilde cos(theta) {upright:.3g} m/s^2 < 0: upside down',
            'angular_acceleration': f'gyro rate change against the accelerometers: slope '
                                    f'{slope:.2f}, reversed'}
        return '; '.join(words[name] for name in self._failed)

    def update(self, t, front, rear, front_variance, rear_variance, gyro):
        """
        Add one set; return the names of the failing CHECKS (an empty tuple while consistent).

        front, rear: body-frame [x, y, z] and per-axis variances; gyro: None when stale, else
        (omega_body [x, y, z], variances [x, y, z]). Non-finite input is skipped (the estimator
        flags it).
        """
        if self._used is not None and 0.0 <= t - self._used < MIN_INTERVAL:
            return self._verdict_of_used
        d = self._d
        z1x, z1y, z1z = front[0] - rear[0], front[1] - rear[1], front[2] - rear[2]
        var_x = front_variance[0] + rear_variance[0]
        var_y = front_variance[1] + rear_variance[1]
        var_z = front_variance[2] + rear_variance[2]
        if not math.isfinite(z1x + z1y + z1z + var_x + var_y + var_z):
            return ()
        floor = _PAIR_LIMIT
        k2 = _K2
        self._used = t
        z2y = 0.5 * (front[1] + rear[1])
        self._lateral.add(t, (_capped(z1y * z1y, floor + k2 * var_y), var_y,
                              _capped(z2y * z2y, _SIDE_LIMIT + _SIDE_NOISE * var_y),
                              0.25 * var_y))
        if gyro is None:
            self._block = self._last = None
            return self._verdict()
        (wx, wy, wz), (vx, vy, vz) = gyro
        if not math.isfinite(wx + wy + wz + vx + vy + vz):
            return ()
        r_x = z1x + d * wy * wy
        var_r_x = var_x + (2.0 * d * wy) ** 2 * vy
        off = wx * wx + wz * wz
        total = off + wy * wy
        off_limit = _GYRO_LIMIT + _GYRO_SHARE * total + k2 * (vx + vz)
        self._gyro.add(t, (_capped(r_x * r_x, floor + k2 * var_r_x), var_r_x,
                           _capped(off, off_limit), vx + vz, total,
                           0.5 * (front[2] + rear[2]) + self._l * wy * wy,
                           0.25 * var_z + (2.0 * self._l * wy) ** 2 * vy))
        self._pitch.add(t, (r_x, z1z, r_x * z1z, z1z * z1z, var_r_x))
        self._add_angular_acceleration(t, wy, vy, -z1z / d)
        return self._verdict()

    def _add_angular_acceleration(self, t, omega, var_omega, omega_dot):
        last, self._last = self._last, (t, omega_dot)
        if last is None or not t > last[0] or self._block is None:
            self._block = (t, omega, var_omega, 0.0)
            return
        start, omega0, var0, integral = self._block
        integral += 0.5 * (omega_dot + last[1]) * (t - last[0])
        if t - start < BLOCK:
            self._block = (start, omega0, var0, integral)
            return
        self._blocks.add(t, ((omega - omega0) * integral, integral * integral, var0 + var_omega))
        self._block = (t, omega, var_omega, 0.0)

    def _verdict(self):
        failed = []
        lateral = sideways = centripetal = off_axis = (0.0, 0.0)
        total = upright = slope = turn = 0.0
        means = self._lateral
        if means.count >= MIN_SAMPLES:
            square, var, side, var_side = means.values
            # mean(r^2) of Gaussian r: mean var, standard deviation var sqrt(2 weight_squares).
            noise = 1.0 + K_SIGMAS * math.sqrt(2.0 * means.weight_squares)
            limit = _PAIR_LIMIT + var * noise
            if square > limit:
                failed.append('lateral')
                lateral = (math.sqrt(square), math.sqrt(limit))
            limit = _SIDE_LIMIT + var_side * noise
            if side > limit:
                failed.append('sideways')
                sideways = (math.sqrt(side), math.sqrt(limit))
        means = self._gyro
        if means.count >= MIN_SAMPLES:
            square, var, off, var_off, total, upright, var_upright = means.values
            spread = math.sqrt(means.weight_squares)
            limit = _PAIR_LIMIT + var * (1.0 + _K_SQRT2 * spread)
            if square > limit:
                failed.append('centripetal')
                centripetal = (math.sqrt(square), math.sqrt(limit))
            # Two axes: mean(off^2) has standard deviation var_off sqrt(weight_squares).
            limit = _GYRO_LIMIT + _GYRO_SHARE * total + var_off * (1.0 + K_SIGMAS * spread)
            if off > limit:
                failed.append('gyro_off_axis')
                off_axis = (math.sqrt(off), math.sqrt(limit))
            if upright < -K_SIGMAS * spread * math.sqrt(max(var_upright, 0.0)):
                failed.append('upright')
        means = self._pitch
        if means.count >= MIN_SAMPLES:
            r, z, rz, zz, var = means.values
            spread_z = zz - z * z
            if spread_z > 0.0:
                # Least-squares slope of r on zeta1_z and its standard error.
                pitch_slope = (rz - r * z) / spread_z
                limit = _PITCH_SLOPE + K_SIGMAS * math.sqrt(
                    var * means.weight_squares / spread_z)
                if abs(pitch_slope) > limit:
                    failed.append('pair_pitch')
                    turn = math.degrees(math.atan(abs(pitch_slope)))
        means = self._blocks
        if means.count >= MIN_BLOCKS:
            ab, bb, var_a = means.values
            # mean(a b) = slope mean(b^2) + noise of standard deviation
            # sigma_a sqrt(mean(b^2) weight_squares).
            if ab < -REVERSED_SLOPE * bb - K_SIGMAS * math.sqrt(var_a * bb * means.weight_squares):
                failed.append('angular_acceleration')
                slope = ab / bb
        self._verdict_of_used = tuple(failed)
        if failed:
            self._failed = self._verdict_of_used
            self._failure = ((lateral, sideways),
                             (centripetal, off_axis, math.sqrt(total), upright), slope, turn)
        return self._verdict_of_used


def mounting_message(failed):
    """Return the status message of the failed checks."""
    return (f"{MSG_MOUNTING} ({', '.join(failed)}): check front_rotation, rear_rotation, "
            'gyro_rotation or calibrate the mounting')


def mounting_status(status, message, failed):
    """
    Return (status, message) of an estimate given the checks of MountingMonitor that failed.

    While a check fails an OK estimate becomes DEGRADED with mounting_message(failed), a
    DEGRADED one keeps its reasons and gets that message after them; INVALID stays as it is.
    """
    if not failed or status == STATUS_INVALID:
        return status, message
    text = mounting_message(failed)
    return STATUS_DEGRADED, f'{message}; {text}' if status == STATUS_DEGRADED else text
