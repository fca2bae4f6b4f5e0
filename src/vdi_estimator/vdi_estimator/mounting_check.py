"""
Is the configured mounting right? Rigid-body consistency of the VDI readings (numpy-free).

After the rotations into vdi_body the readings of a rigid body pitching about y_b must satisfy,
whatever the base does (these are kinematics of the body alone, so base acceleration, heave and
ship motion cannot violate them):

- gyro: the rate is about y_b, omega_x = omega_z = 0 (gyro_off_axis);
- accelerometer pair: zeta1 = f_front - f_rear = (-d omega^2, 0, -d omega_dot), so
  zeta1_x + d omega_g^2 = 0 (centripetal), zeta1_y = 0 (lateral), and the change of omega_g over
  a block of BLOCK s goes with the integral of -zeta1_z / d (angular_acceleration: the slope of
  one on the other over the window is 1, a reversed sign makes it -1);
- a body standing on its base: g_tilde cos(theta) = zeta2_z + l omega_g^2 > 0 (upright), which
  an IMU mounted upside down (roll or pitch 180 deg on every sensor) turns negative, the readings
  of a hanging pendulum that are otherwise consistent.

A sensor rotated but configured unrotated (or with a wrong rotation E = R_configured R_true^T)
breaks them: a gyro with E_yy < cos(GYRO_TOLERANCE) puts the pitch rate on x or z; one
accelerometer rotated relative to the other puts (E - I) f, about g sin(angle) for a tilt of the
rotation axis from the specific force, into zeta1; both rotated alike turn zeta1 itself (by a
pitch alpha: d omega_dot sin(alpha) into the centripetal residual; a yaw of 180 deg reverses
-d omega^2 and the angular acceleration, and theta's sign). `MountingMonitor` keeps the last
WINDOW s (at least MIN_SAMPLES sets) and fails a check while its mean square exceeds the noise
(K_SIGMAS, from the reported variances) plus a floor for real-robot tolerances; each sample's
square is capped, so one spike cannot fail a window. The first verdict comes after MIN_SAMPLES
sets (0.2 s at 100 Hz, 2 s at 10 Hz). A body tilted sideways (a roll of the mounting about x_b
or z_b turning g onto y_b) is the estimator's out-of-plane check (|f_y|, per sample).

What it cannot catch: a gyro rotated about y_b alone (harmless: it measures the same rate); both
accelerometers rotated alike about y_b by an angle alpha with d |omega_dot| sin(alpha) below
ACCEL_PAIR_FLOOR (theta is then offset by alpha, exactly; 10 deg needs |omega_dot| > 4 rad/s^2),
or alike about the specific force (z_b when upright) while the body hardly moves; a rotation of
less than about ACCEL_PAIR_FLOOR / g = 1 deg between the accelerometers; anything on a body that
does not move at all (nothing then tells a rotation from a tilt). `calibrate_mounting`
(mounting_calibration.py) is what removes these.
"""

from collections import deque
import math

from vdi_estimator.estimate import geometry_lengths

WINDOW = 0.5               # s of samples in the consistency statistics ...
MIN_SAMPLES = 20           # ... but at least this many (and no verdict on fewer)
K_SIGMAS = 6.0             # noise margin of each statistic (false alarm < 1e-8 per test)
# g sin(1 deg): a 1 deg relative rotation of one accelerometer moves this much of g into zeta1,
# which the lever arm l/d turns into 1.4 m/s^2 of g_tilde (l/d = 8): worth flagging.
ACCEL_PAIR_FLOOR = 0.17    # m/s^2, RMS of the zeta1 residuals tolerated
GYRO_TOLERANCE = math.radians(10.0)   # off-axis share of the rate tolerated (1.5 % rate error)
GYRO_FLOOR = 0.02          # rad/s, RMS off-axis rate tolerated (a real body yaws and rolls a bit)
# A sample's square enters the means clipped at OUTLIER_CAP^2 times its limit: one spike (a shock,
# a glitch) cannot fail a window, a wrong mounting (every sample off) still does.
OUTLIER_CAP = 3.0
# Angular acceleration: blocks of BLOCK s; per block a = change of omega_g, b = integral of
# -zeta1_z / d. A right mounting gives a = b (slope 1; the effort's steps between samples shift
# b by about a sample); the slope of a on b below -REVERSED_SLOPE is a reversed sign.
BLOCK = 0.05
REVERSED_SLOPE = 0.5
MIN_BLOCKS = 4

MSG_MOUNTING = 'mounting: readings inconsistent with the configured *_rotation'
CHECKS = ('centripetal', 'lateral', 'gyro_off_axis', 'angular_acceleration', 'upright')


class _WindowSums:
    """Running sums of rows of floats over the last `window` s, at least MIN_SAMPLES rows."""

    def __init__(self, width, window, minimum=MIN_SAMPLES):
        self._window = window
        self._minimum = minimum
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
        while len(self._rows) > self._minimum and self._rows[0][0] <= t - self._window:
            old = self._rows.popleft()[1]
            self.sums = [s - v for s, v in zip(self.sums, old)]

    def means(self):
        n = len(self._rows)
        return [s / n for s in self.sums] if n >= self._minimum else None


def _capped(square, limit):
    return min(square, OUTLIER_CAP * OUTLIER_CAP * limit)


class MountingMonitor:
    """
    The consistency statistics of the last WINDOW s and the checks they fail, if any.

    Feed every synchronized set to `update`, in time order. `details` describes the latest
    failure with its figures (for diagnostics; the failing names stay stable for the status).
    """

    def __init__(self, geometry, window=WINDOW):
        """Take the geometry ((l, d) or an object with them, as the estimators) and WINDOW."""
        self._l, self._d = geometry_lengths(geometry)
        # r_x^2, var r_x, r_y^2, var r_y (capped squares)
        self._pair = _WindowSums(4, window)
        # off-axis rate^2 (capped), its variance, total rate^2, g~ cos(theta), its variance
        self._gyro = _WindowSums(5, window)
        # Blocks: a b, b^2, variance of a
        self._blocks = _WindowSums(3, window, MIN_BLOCKS)
        self.reset()

    def reset(self):
        """Forget every sample (a restart, or a new mounting configuration)."""
        self._pair.clear()
        self._gyro.clear()
        self._blocks.clear()
        self._block = None   # (start t, omega at start, its variance, integral so far)
        self._last = None    # (t, omega_dot) of the previous set with a gyro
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
        floor = ACCEL_PAIR_FLOOR * ACCEL_PAIR_FLOOR
        lateral = _capped(z1y * z1y, floor + K_SIGMAS * K_SIGMAS * var_y)
        if gyro is None:
            self._block = self._last = None
            self._pair.add(t, (0.0, 0.0, lateral, var_y))
            return self._verdict()
        (wx, wy, wz), (vx, vy, vz) = gyro
        if not math.isfinite(wx + wy + wz + vx + vy + vz):
            return ()
        r_x = z1x + d * wy * wy
        var_r_x = var_x + (2.0 * d * wy) ** 2 * vy
        self._pair.add(t, (_capped(r_x * r_x, floor + K_SIGMAS * K_SIGMAS * var_r_x), var_r_x,
                           lateral, var_y))
        total = wx * wx + wy * wy + wz * wz
        off_limit = (GYRO_FLOOR ** 2 + math.sin(GYRO_TOLERANCE) ** 2 * total
                     + K_SIGMAS * K_SIGMAS * (vx + vz))
        upright = 0.5 * (front[2] + rear[2]) + self._l * wy * wy
        self._gyro.add(t, (_capped(wx * wx + wz * wz, off_limit), vx + vz, total, upright,
                           0.25 * var_z + (2.0 * self._l * wy) ** 2 * vy))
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
        a = omega - omega0
        self._blocks.add(t, (a * integral, integral * integral, var0 + var_omega))
        self._block = (t, omega, var_omega, 0.0)

    def _verdict(self):
        failed, reasons = [], []
        means = self._pair.means()
        if means:
            sq_x, var_x, sq_y, var_y = means
            n = len(self._pair)
            for name, sq, var in (('centripetal', sq_x, var_x), ('lateral', sq_y, var_y)):
                # mean(r^2) of n Gaussian samples: mean var, standard deviation var sqrt(2/n).
                limit = ACCEL_PAIR_FLOOR ** 2 + var * (1.0 + K_SIGMAS * math.sqrt(2.0 / n))
                if sq > limit:
                    failed.append(name)
                    reasons.append(f'front - rear {name} residual {math.sqrt(sq):.3g} m/s^2 '
                                   f'RMS > {math.sqrt(limit):.3g}')
        means = self._gyro.means()
        if means:
            off, var, total, upright, var_upright = means
            n = len(self._gyro)
            # Two axes: mean(off^2) has standard deviation var / sqrt(n).
            limit = (GYRO_FLOOR ** 2 + math.sin(GYRO_TOLERANCE) ** 2 * total
                     + var * (1.0 + K_SIGMAS / math.sqrt(n)))
            if off > limit:
                failed.append('gyro_off_axis')
                reasons.append(f'gyro off-axis rate {math.sqrt(off):.3g} rad/s RMS of '
                               f'{math.sqrt(total):.3g} > {math.sqrt(limit):.3g}')
            if upright < -K_SIGMAS * math.sqrt(max(var_upright, 0.0) / n):
                failed.append('upright')
                reasons.append(f'g_tilde cos(theta) {upright:.3g} m/s^2 < 0: upside down')
        means = self._blocks.means()
        if means:
            ab, bb, var_a = means
            n = len(self._blocks)
            # sum(a b) = slope sum(b^2) + noise of standard deviation sigma_a sqrt(sum(b^2)).
            if ab * n < -REVERSED_SLOPE * bb * n - K_SIGMAS * math.sqrt(var_a * bb * n):
                failed.append('angular_acceleration')
                reasons.append(f'gyro rate change against the accelerometers: slope '
                               f'{ab / bb:.2f}, reversed')
        if failed:
            self.details = '; '.join(reasons)
        return tuple(failed)


def mounting_message(failed):
    """Return the status message of the failed checks."""
    return (f"{MSG_MOUNTING} ({', '.join(failed)}): check front_rotation, rear_rotation, "
            'gyro_rotation or calibrate the mounting')
