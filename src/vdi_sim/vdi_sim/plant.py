"""
Planar body on a moving base: the simulated plant of the VDI (vdi-model.md section 4).

Two actuations:

- ``'torque'``: the base follows a prescribed acceleration ``profile(t) -> (a_h, a_z)`` and the
  effort is the torque T_C at O on the body (N m, + about +y)::

      I_O beta'' = m r_C [(g + a_z) sin(beta) - a_h cos(beta)] - K_d omega + T_C

- ``'acceleration'``: the base is massless and the effort is the horizontal force F_C on it (N,
  + along +x); a_h follows from the dynamics::

      A beta'' = -K_d omega - m r_C^2 sb cb omega^2 + m (g + a_z) r_C sb - r_C cb F_C,
      A = I_C + m r_C^2 sb^2
      m a_h = F_C - m r_C cb beta'' + m r_C sb omega^2

  The profile may prescribe a vertical (heave) acceleration a_z of the base here but no a_h. A
  prescribed a_z enters exactly as g -> g + a_z in the pitch equation (the Lagrangian with z(t)
  prescribed gives this; the horizontal equation has no z term), the spec's form for a_z = 0.

The state (t, beta, omega, base_position, base_velocity) is integrated with classic RK4 in plain
floats, the profile evaluated at the stage times. Once |beta| >= fall_angle the body lies on the
ground: ``fallen`` latches, omega and the base velocity are set to 0 and only t advances (so
stamps stay monotonic); truth() then reports a plant at rest (omega_dot = a_h = a_z = 0).
"""

from dataclasses import dataclass
import math
import numbers

from vdi_common.actuation import ACTUATIONS


def require_finite(name, value):
    """Raise ValueError naming the quantity unless value is finite."""
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value!r}')


def require_positive(name, value):
    """Raise ValueError naming the quantity unless value is finite and > 0."""
    require_finite(name, value)
    if value <= 0.0:
        raise ValueError(f'{name} must be > 0, got {value!r}')


def _require_finite_state(beta, omega):
    # An RK stage can overflow before the substep ends; math.sin(inf) would say less.
    if not math.isfinite(beta + omega):
        raise ValueError(f'integration made the state non-finite (beta={beta!r}, '
                         f'omega={omega!r}); the step is discarded, the state left unchanged')


def _no_base_motion(t):
    return 0.0, 0.0


@dataclass(frozen=True)
class PlantParams:
    """Physical parameters of the body; defaults are Table I with I_C = m L^2 / 12 (spec 4)."""

    mass: float = 85.0
    com_distance: float = 1.25
    inertia_com: float = 22.95
    damping: float = 2.0
    gravity: float = 9.81
    fall_angle: float = math.pi / 2

    def __post_init__(self):
        require_positive('mass', self.mass)
        require_positive('com_distance', self.com_distance)
        require_positive('inertia_com', self.inertia_com)
        require_finite('damping', self.damping)
        if self.damping < 0.0:
            raise ValueError(f'damping must be >= 0, got {self.damping!r}')
        require_positive('gravity', self.gravity)
        # math.inf is allowed: a plant that never falls (tests of the hanging pendulum).
        if not self.fall_angle > 0.0:
            raise ValueError(f'fall_angle must be > 0, got {self.fall_angle!r}')

    @property
    def inertia_base(self) -> float:
        """Return I_O = I_C + m r_C^2, the inertia about the base joint O."""
        return self.inertia_com + self.mass * self.com_distance ** 2


@dataclass(frozen=True)
class PlantTruth:
    """
    Ground truth at one instant, the fields of vdi_msgs/PendulumState in SI units.

    theta = beta - phi (not wrapped), phi = atan2(a_h, g + a_z), g_tilde = hypot(a_h, g + a_z).
    """

    t: float
    beta: float
    omega: float
    omega_dot: float
    theta: float
    phi: float
    g_tilde: float
    base_position: float
    base_velocity: float
    base_acceleration: float
    base_vertical_acceleration: float
    effort: float
    fallen: bool


class Plant:
    """Body on a base, integrated with RK4; see the module docstring for the equations."""

    def __init__(self, params=None, actuation='torque', profile=None, beta=0.0, omega=0.0):
        """
        Create the plant at (beta, omega) on a resting base, t = 0.

        params: PlantParams (defaults if None). actuation: 'torque' or 'acceleration'.
        profile: callable t -> (a_h, a_z) in m/s^2, None for a base without prescribed motion.
        Raise ValueError on an unknown actuation or an invalid initial state.
        """
        if actuation not in ACTUATIONS:
            raise ValueError(f'actuation must be one of {ACTUATIONS}, got {actuation!r}')
        self._params = PlantParams() if params is None else params
        self._actuation = actuation
        self._profile = _no_base_motion if profile is None else profile
        p = self._params
        # Plain floats for the inner loop.
        self._gravity = float(p.gravity)
        self._mass = float(p.mass)
        self._com = float(p.com_distance)
        self._inertia_com = float(p.inertia_com)
        self._inertia_base = float(p.inertia_base)
        self._damping = float(p.damping)
        self._mass_com = self._mass * self._com
        self._mass_com_sq = self._mass_com * self._com
        self._fall_angle = float(p.fall_angle)
        self._accelerations = (self._torque_accelerations if actuation == 'torque'
                               else self._force_accelerations)
        self.reset(beta, omega)

    def reset(self, beta, omega):
        """
        Restart at t = 0 from (beta, omega) with the base at rest at position 0.

        Raise ValueError if beta or omega is non-finite or |beta| >= fall_angle.
        """
        require_finite('beta', beta)
        require_finite('omega', omega)
        if abs(beta) >= self._fall_angle:
            raise ValueError(f'|beta| = {abs(beta)!r} is at or beyond fall_angle = '
                             f'{self._fall_angle!r}: the body would start on the ground')
        self._t = 0.0
        self._beta = float(beta)
        self._omega = float(omega)
        self._position = 0.0
        self._velocity = 0.0
        self._fallen = False

    @property
    def params(self) -> PlantParams:
        """Return the physical parameters."""
        return self._params

    @property
    def actuation(self) -> str:
        """Return 'torque' or 'acceleration'."""
        return self._actuation

    @property
    def profile(self):
        """Return the base-acceleration profile, t -> (a_h, a_z)."""
        return self._profile

    @property
    def t(self) -> float:
        """Return the simulated time in s."""
        return self._t

    @property
    def beta(self) -> float:
        """Return the body pitch from gravity in rad."""
        return self._beta

    @property
    def omega(self) -> float:
        """Return the body pitch rate in rad/s."""
        return self._omega

    @property
    def base_position(self) -> float:
        """Return the base position along world x in m."""
        return self._position

    @property
    def base_velocity(self) -> float:
        """Return the base velocity along world x in m/s."""
        return self._velocity

    @property
    def fallen(self) -> bool:
        """Return True once the body has reached the ground (latched until reset)."""
        return self._fallen

    def _base_acceleration(self, t):
        a_h, a_z = self._profile(t)
        if not math.isfinite(a_h + a_z):
            raise ValueError(f'profile returned a non-finite base acceleration at t={t!r}: '
                             f'a_h={a_h!r}, a_z={a_z!r}')
        return a_h, a_z

    def _torque_accelerations(self, t, beta, omega, torque):
        """Return (omega_dot, a_h, a_z) with the base motion prescribed by the profile."""
        _require_finite_state(beta, omega)
        a_h, a_z = self._base_acceleration(t)
        gravity_torque = self._mass_com * ((self._gravity + a_z) * math.sin(beta)
                                           - a_h * math.cos(beta))
        omega_dot = (gravity_torque - self._damping * omega + torque) / self._inertia_base
        return omega_dot, a_h, a_z

    def _force_accelerations(self, t, beta, omega, force):
        """Return (omega_dot, a_h, a_z) of the massless base pushed by the force F_C."""
        _require_finite_state(beta, omega)
        profile_a_h, a_z = self._base_acceleration(t)
        if profile_a_h != 0.0:
            raise ValueError(f'profile prescribes a_h={profile_a_h!r} at t={t!r}, but in '
                             'acceleration mode a_h follows from the force; use a heave-only '
                             'profile')
        sin_b = math.sin(beta)
        cos_b = math.cos(beta)
        omega_sq = omega * omega
        inertia = self._inertia_com + self._mass_com_sq * sin_b * sin_b
        omega_dot = (-self._damping * omega
                     - self._mass_com_sq * sin_b * cos_b * omega_sq
                     + self._mass_com * (self._gravity + a_z) * sin_b
                     - self._com * cos_b * force) / inertia
        a_h = force / self._mass + self._com * (sin_b * omega_sq - cos_b * omega_dot)
        return omega_dot, a_h, a_z

    def truth(self, effort) -> PlantTruth:
        """
        Return the ground truth at the current state with this effort acting.

        Raise ValueError if the effort is non-finite.
        """
        require_finite('effort', effort)
        if self._fallen:
            omega_dot, a_h, a_z = 0.0, 0.0, 0.0
        else:
            omega_dot, a_h, a_z = self._accelerations(self._t, self._beta, self._omega, effort)
        vertical = self._gravity + a_z
        phi = math.atan2(a_h, vertical)
        return PlantTruth(
            t=self._t, beta=self._beta, omega=self._omega, omega_dot=omega_dot,
            theta=self._beta - phi, phi=phi, g_tilde=math.hypot(a_h, vertical),
            base_position=self._position, base_velocity=self._velocity,
            base_acceleration=a_h, base_vertical_acceleration=a_z,
            effort=float(effort), fallen=self._fallen)

    def step(self, effort, dt, substeps=1):
        """
        Advance by dt with the effort held, in `substeps` RK4 steps.

        Stop integrating at the substep where |beta| reaches fall_angle (fallen latches); a
        fallen plant only advances t. Raise ValueError on a non-finite effort, dt <= 0,
        substeps < 1, or if the step would make the state non-finite (the state is then left
        unchanged).
        """
        require_finite('effort', effort)
        require_positive('dt', dt)
        if (isinstance(substeps, bool) or not isinstance(substeps, numbers.Integral)
                or substeps < 1):
            raise ValueError(f'substeps must be an integer >= 1, got {substeps!r}')
        t_end = self._t + dt
        if self._fallen:
            self._t = t_end
            return
        h = dt / substeps
        half = 0.5 * h
        sixth = h / 6.0
        acc = self._accelerations
        t = self._t
        beta, omega = self._beta, self._omega
        x, v = self._position, self._velocity
        for i in range(substeps):
            wd1, ah1, _ = acc(t, beta, omega, effort)
            w2 = omega + half * wd1
            v2 = v + half * ah1
            wd2, ah2, _ = acc(t + half, beta + half * omega, w2, effort)
            w3 = omega + half * wd2
            v3 = v + half * ah2
            wd3, ah3, _ = acc(t + half, beta + half * w2, w3, effort)
            w4 = omega + h * wd3
            v4 = v + h * ah3
            wd4, ah4, _ = acc(t + h, beta + h * w3, w4, effort)
            beta += sixth * (omega + 2.0 * (w2 + w3) + w4)
            omega += sixth * (wd1 + 2.0 * (wd2 + wd3) + wd4)
            x += sixth * (v + 2.0 * (v2 + v3) + v4)
            v += sixth * (ah1 + 2.0 * (ah2 + ah3) + ah4)
            # Restart from t_k each substep so rounding does not accumulate in the stage times.
            t = self._t + (i + 1) * h
            if not math.isfinite(beta + omega + x + v):
                raise ValueError(
                    f'integration made the state non-finite at t={t!r} (beta={beta!r}, '
                    f'omega={omega!r}, base_position={x!r}, base_velocity={v!r}); the step is '
                    'discarded, the state left unchanged')
            if abs(beta) >= self._fall_angle:
                self._fallen = True
                omega = 0.0
                v = 0.0
                break
        self._t = t_end
        self._beta, self._omega = beta, omega
        self._position, self._velocity = x, v
