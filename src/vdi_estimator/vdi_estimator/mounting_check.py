"""
Is the configured mounting right? Rigid-body consistency of the VDI readings (numpy-free).

After the rotations into vdi_body the readings of a rigid body pitching about y_b must satisfy,
whatever the base does (these are kinematics of the body alone, so base acceleration, heave and
ship motion cannot violate them):

- gyro: the rate is about y_b, omega_x = omega_z = 0;
- accelerometer pair: zeta1 = f_front - f_rear = (-d omega^2, 0, -d omega_dot), so
  zeta1_x + d omega_g^2 = 0 (centripetal), zeta1_y = 0 (lateral), and the change of omega_g over
  a lag equals the integral of -zeta1_z / d (angular acceleration);
- a body standing on its base: g_tilde cos(theta) = zeta2_z + l omega_g^2 > 0 (upright), which
  an IMU mounted upside down (roll or pitch 180 deg on every sensor) turns negative, the readings
  of a hanging pendulum that are otherwise consistent.

A sensor rotated but configured unrotated (or with a wrong rotation E = R_configured R_true^T)
breaks them: a gyro with E_yy < cos(GYRO_TOLERANCE) puts the pitch rate on x or z; one
accelerometer rotated relative to the other puts (E - I) f, about g sin(angle) for a tilt of the
rotation axis from the specific force, into zeta1; both rotated alike mix zeta1 itself (a yaw of
180 deg reverses the sign of -d omega^2 and of the angular acceleration, i.e. theta's sign).
`MountingMonitor` keeps the last WINDOW s of residuals and returns a reason while one exceeds
its noise (K_SIGMAS, from the reported variances) plus a floor for real-robot tolerances.

What it cannot catch (the estimator's per-sample out-of-plane check, |f_y|, catches part of it):
a gyro rotated about y_b alone (harmless: it measures the same rate); both accelerometers
rotated alike about y_b by less than about 30 deg (theta is then offset by that angle, exactly:
only the angular acceleration reveals it, by d |omega_dot| sin(angle)); both rotated alike about
the specific force (z_b when upright) while |f_x| < 0.5 m/s^2 and the body hardly moves; any
rotation of less than about ACCEL_PAIR_FLOOR / g = 1 deg between the accelerometers, or on a body
that does not move at all (nothing then tells a rotation from a tilt). `calibrate_mounting`
(mounting_calibration.py) is what removes these.
"""

from collections import deque
import math

from vdi_estimator.estimate import geometry_lengths

WINDOW = 0.5               # s of samples in the consistency statistics
K_SIGMAS = 6.0             # noise margin of each statistic (false alarm < 1e-8 per test)
# g sin(1 deg): a 1 deg relative rotation of one accelerometer moves this much of g into zeta1,
# which the lever arm l/d turns into 1.4 m/s^2 of g_tilde (l/d = 8): worth flagging.
ACCEL_PAIR_FLOOR = 0.17    # m/s^2, RMS of the zeta1 residuals tolerated
GYRO_TOLERANCE = math.radians(10.0)   # off-axis share of the rate tolerated (1.5 % rate error)
GYRO_FLOOR = 0.02          # rad/s, RMS off-axis rate tolerated (a real body yaws and rolls a bit)
# Relative mismatch of the angular acceleration tolerated: the effort's steps between samples
# and sensor scale errors; a reversed sign (a 180 deg error) is a mismatch of 2.
OMEGA_DOT_TOLERANCE = 0.5
SAMPLE_SHIFTS = 2.0        # samples of |omega_dot| at each end of the lag tolerated
OMEGA_DOT_LAG = 0.25       # s over which omega_g's change is compared with the integral

MSG_MOUNTING = 'mounting: readings inconsistent with the configured *_rotation'
CHECKS = ('centripetal', 'lateral', 'gyro_off_axis', 'angular_acceleration', 'upright')


class _WindowSums:
    """Running sums of rows of floats over the samples of the last `window` s."""

    def __init__(self, width, window):
        self._window = window
        self._rows = deque()
        self.sums = [0.0] * width

    def clear(self):
        self._rows.clear()
        self.sums = [0.0] * len(self.sums)

    def __len__(self):
        return len(self._rows)

    def add(self, t, row):
        self._rows.append((t, row))
        self.sums = [s + v for s, v in zip(self.sums, row)]
        while self._rows and self._rows[0][0] <= t - self._window:
            old = self._rows.popleft()[1]
            self.sums = [s - v for s, v in zip(self.sums, old)]


class MountingMonitor:
    """
    The consistency statistics of the last WINDOW s and the checks they fail, if any.

    Feed every synchronized set to `update`, in time order. `details` describes the latest
    failure with its figures (for diagnostics; the failing names stay stable for the status).
    """

    def __init__(self, geometry, window=WINDOW):
        """Take the geometry ((l, d) or an object with them, as the estimators) and WINDOW."""
        self._l, self._d = geometry_lengths(geometry)
        self._window = float(window)
        # r_x^2, var r_x, r_y^2, var r_y, g~ cos(theta), its variance
        self._pair = _WindowSums(6, window)
        self._gyro = _WindowSums(3, window)   # off-axis^2, its variance, total rate^2
        self._lagged = deque()                 # (t, omega, integral, its variance, var omega)
        self.reset()

    def reset(self):
        """Forget every sample (a restart, or a new mounting configuration)."""
        self._pair.clear()
        self._gyro.clear()
        self._lagged.clear()
        self._integral = self._integral_variance = 0.0
        self._last = None   # (t, omega_dot, its variance) of the previous set with a gyro
        self.details = ''

    def update(self, t, front, rear, front_variance, rear_variance, gyro):
        """
        Add one set; return the names of the failing CHECKS (an empty tuple while consistent).

        front, rear: body-frame [x, y, z] and per-axis variances; gyro: None when stale, else
        (omega_body [x, y, z], variances [x, y, z]). Non-finite input is skipped (the estimator
        flags it).
        """
        d = self._d
        z1x, z1y, z1z = (f - r for f, r in zip(front, rear))
        var_x = front_variance[0] + rear_variance[0]
        var_y = front_variance[1] + rear_variance[1]
        var_z = front_variance[2] + rear_variance[2]
        if not math.isfinite(z1x + z1y + z1z + var_x + var_y + var_z):
            return ()
        if gyro is None:
            self._lagged.clear()
            self._last = None
            self._pair.add(t, (0.0, 0.0, z1y * z1y, var_y, 0.0, 0.0))
            return self._verdict()
        (wx, wy, wz), (vx, vy, vz) = gyro
        if not math.isfinite(wx + wy + wz + vx + vy + vz):
            return ()
        r_x = z1x + d * wy * wy
        upright = 0.5 * (front[2] + rear[2]) + self._l * wy * wy
        self._pair.add(t, (r_x * r_x, var_x + (2.0 * d * wy) ** 2 * vy, z1y * z1y, var_y,
                           upright, 0.25 * var_z + (2.0 * self._l * wy) ** 2 * vy))
        self._gyro.add(t, (wx * wx + wz * wz, vx + vz, wx * wx + wy * wy + wz * wz))
        self._add_angular_acceleration(t, wy, vy, -z1z / d, var_z / (d * d))
        return self._verdict()

    def _add_angular_acceleration(self, t, omega, var_omega, omega_dot, var_omega_dot):
        if self._last is not None and t > self._last[0]:
            dt = t - self._last[0]
            self._integral += 0.5 * (omega_dot + self._last[1]) * dt
            self._integral_variance += 0.25 * (var_omega_dot + self._last[2]) * dt * dt
        else:
            self._lagged.clear()
        self._last = (t, omega_dot, var_omega_dot)
        self._lagged.append((t, omega, self._integral, self._integral_variance, var_omega,
                             abs(omega_dot)))
        while len(self._lagged) > 1 and self._lagged[1][0] <= t - OMEGA_DOT_LAG:
            self._lagged.popleft()

    def _verdict(self):
        failed, reasons = [], []
        n = len(self._pair)
        if n:
            sq_x, var_x, sq_y, var_y, upright, var_upright = (s / n for s in self._pair.sums)
            # Mean over the sets with a gyro (the others add zeros): negative beyond noise.
            if upright < -K_SIGMAS * math.sqrt(max(var_upright, 0.0) / n):
                failed.append('upright')
                reasons.append(f'g_tilde cos(theta) {upright:.3g} m/s^2 < 0: upside down')
            for axis, sq, var in (('x', sq_x, var_x), ('y', sq_y, var_y)):
                # mean(r^2) of n Gaussian samples: mean var, standard deviation var sqrt(2/n).
                limit = ACCEL_PAIR_FLOOR ** 2 + var * (1.0 + K_SIGMAS * math.sqrt(2.0 / n))
                if sq > limit and sq > 0.0:
                    what = 'centripetal' if axis == 'x' else 'lateral'
                    failed.append(what)
                    reasons.append(f'front - rear {what} residual {math.sqrt(sq):.3g} m/s^2 '
                                   f'RMS > {math.sqrt(limit):.3g}')
        n = len(self._gyro)
        if n:
            off, var, total = (s / n for s in self._gyro.sums)
            # Two axes: mean(off^2) has standard deviation var / sqrt(n).
            limit = (GYRO_FLOOR ** 2 + math.sin(GYRO_TOLERANCE) ** 2 * total
                     + var * (1.0 + K_SIGMAS / math.sqrt(n)))
            if off > limit:
                failed.append('gyro_off_axis')
                reasons.append(f'gyro off-axis rate {math.sqrt(off):.3g} rad/s RMS of '
                               f'{math.sqrt(total):.3g} > {math.sqrt(limit):.3g}')
        if len(self._lagged) > 1:
            t0, w0, i0, v0, var0, a0 = self._lagged[0]
            t1, w1, i1, v1, var1, a1 = self._lagged[-1]
            if t1 - t0 >= 0.5 * OMEGA_DOT_LAG:
                change = w1 - w0
                residual = change - (i1 - i0)
                sigma = math.sqrt(max(var0 + var1 + v1 - v0, 0.0))
                # A sample's omega_dot holds the effort of the interval before it, the change of
                # omega that of the interval after: up to a sample of omega_dot at each end.
                step = (t1 - t0) / (len(self._lagged) - 1)
                limit = (K_SIGMAS * sigma + OMEGA_DOT_TOLERANCE * abs(change)
                         + SAMPLE_SHIFTS * step * (a0 + a1))
                if abs(residual) > limit:
                    failed.append('angular_acceleration')
                    reasons.append(f'gyro rate change {change:.3g} rad/s vs {i1 - i0:.3g} from '
                                   f'the accelerometers over {t1 - t0:.2f} s')
        if failed:
            self.details = '; '.join(reasons)
        return tuple(failed)


def mounting_message(failed):
    """Return the status message of the failed checks."""
    return (f"{MSG_MOUNTING} ({', '.join(failed)}): check front_rotation, rear_rotation, "
            'gyro_rotation or calibrate the mounting')
