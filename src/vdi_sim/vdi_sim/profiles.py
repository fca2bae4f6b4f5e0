"""
Prescribed base accelerations: callables t -> (a_h, a_z) in m/s^2 for vdi_sim.plant.

a_h is the horizontal acceleration of the base along world x, a_z its vertical ("heave")
acceleration along world z (up). The 3-D plant also takes a sideways ("sway") acceleration a_y
along world y: `three_axis(t) -> (a_x, a_y, a_z)`; the planar plant ignores it. Scalar t only:
the plant evaluates them at RK4 stage times, where math beats numpy by an order of magnitude.
"""

import math

from vdi_sim.plant import require_finite, require_positive

PROFILE_KINDS = ('none', 'step', 'square', 'smooth_square', 'sine')


class Profile:
    """
    Horizontal profile of one kind plus a vertical heave sine and a sideways sway sine.

    With A = amplitude, T = period, H = heave_amplitude, T_h = heave_period and t >= 0:

    - ``'none'``:   a_h = 0
    - ``'step'``:   a_h = 0 for t < T/2, a_h = A for t >= T/2
    - ``'square'``: a_h = +A for (t mod T) < T/2, a_h = -A otherwise (+A from t = 0)
    - ``'smooth_square'``: the square wave with raised-cosine edges of ``edge`` s: each switch
      at t_n = n T/2 (n >= 1) goes from -s A to s A as s A (-cos(pi (t - t_n) / edge)) over
      [t_n, t_n + edge] (s = +1 for even n); edge <= T/2
    - ``'sine'``:   a_h = A sin(2 pi t / T)

    and for every kind a_z = H sin(2 pi t / T_h) (0 when H = 0) and, for the 3-D plant only,
    a_y = S sin(2 pi t / T_s) with S = sway_amplitude, T_s = sway_period. A heave with H >= g
    lets the specific force at the base vanish (free fall).
    """

    def __init__(self, kind='none', amplitude=0.0, period=1.0, heave_amplitude=0.0,
                 heave_period=1.0, edge=0.05, sway_amplitude=0.0, sway_period=1.0):
        """Validate and store the parameters; raise ValueError naming a bad one."""
        if kind not in PROFILE_KINDS:
            raise ValueError(f'kind must be one of {PROFILE_KINDS}, got {kind!r}')
        require_finite('amplitude', amplitude)
        require_positive('period', period)
        require_finite('heave_amplitude', heave_amplitude)
        require_positive('heave_period', heave_period)
        require_positive('edge', edge)
        if kind == 'smooth_square' and edge > 0.5 * period:
            raise ValueError(f'edge must be <= period / 2, got {edge!r}')
        self.edge = float(edge)
        require_finite('sway_amplitude', sway_amplitude)
        require_positive('sway_period', sway_period)
        self.kind = kind
        self.amplitude = float(amplitude)
        self.period = float(period)
        self.heave_amplitude = float(heave_amplitude)
        self.heave_period = float(heave_period)
        self.sway_amplitude = float(sway_amplitude)
        self.sway_period = float(sway_period)
        self._horizontal = getattr(self, '_' + kind)

    def __repr__(self):
        """Return the constructor call that makes this profile."""
        return (f'Profile(kind={self.kind!r}, amplitude={self.amplitude!r}, '
                f'period={self.period!r}, heave_amplitude={self.heave_amplitude!r}, '
                f'heave_period={self.heave_period!r}, edge={self.edge!r}, '
                f'sway_amplitude={self.sway_amplitude!r}, sway_period={self.sway_period!r})')

    def __call__(self, t):
        """Return (a_h, a_z) at time t."""
        if self.heave_amplitude == 0.0:
            a_z = 0.0
        else:
            a_z = self.heave_amplitude * math.sin(2.0 * math.pi * t / self.heave_period)
        return self._horizontal(t), a_z

    def three_axis(self, t):
        """Return (a_x, a_y, a_z) at time t: a_x = a_h, the sway a_y, the heave a_z."""
        a_x, a_z = self(t)
        if self.sway_amplitude == 0.0:
            return a_x, 0.0, a_z
        return a_x, self.sway_amplitude * math.sin(2.0 * math.pi * t / self.sway_period), a_z

    def _none(self, t):
        return 0.0

    def _step(self, t):
        return self.amplitude if t >= 0.5 * self.period else 0.0

    def _square(self, t):
        return self.amplitude if t % self.period < 0.5 * self.period else -self.amplitude

    def _smooth_square(self, t):
        half = 0.5 * self.period
        n = math.floor(t / half)
        level = self.amplitude if n % 2 == 0 else -self.amplitude
        into = t - n * half
        if n < 1 or into >= self.edge:
            return level
        return -level * math.cos(math.pi * into / self.edge)

    def _sine(self, t):
        return self.amplitude * math.sin(2.0 * math.pi * t / self.period)


class Sum:
    """Sum of base-acceleration profiles: any callables t -> (a_h, a_z)."""

    def __init__(self, *profiles):
        """Store the profiles to add; none gives a base at rest."""
        self.profiles = profiles

    def __repr__(self):
        """Return the constructor call that makes this sum."""
        return 'Sum(' + ', '.join(repr(p) for p in self.profiles) + ')'

    def __call__(self, t):
        """Return the summed (a_h, a_z) at time t."""
        a_h = 0.0
        a_z = 0.0
        for profile in self.profiles:
            h, z = profile(t)
            a_h += h
            a_z += z
        return a_h, a_z

    def three_axis(self, t):
        """Return the summed (a_x, a_y, a_z) at time t (a_y = 0 for a planar-only profile)."""
        total = [0.0, 0.0, 0.0]
        for profile in self.profiles:
            for i, a in enumerate(three_axis_acceleration(profile, t)):
                total[i] += a
        return tuple(total)


def three_axis_acceleration(profile, t):
    """Return (a_x, a_y, a_z) of a profile: its three_axis(t), or (a_h, 0, a_z) of a planar one."""
    three_axis = getattr(profile, 'three_axis', None)
    if three_axis is not None:
        return three_axis(t)
    a_h, a_z = profile(t)
    return a_h, 0.0, a_z


def make_profile(kind='none', amplitude=0.0, period=1.0, heave_amplitude=0.0, heave_period=1.0,
                 edge=0.05, sway_amplitude=0.0, sway_period=1.0):
    """
    Return the Profile of this kind (definitions in the Profile docstring).

    kind: 'none' | 'step' | 'square' | 'smooth_square' | 'sine'; amplitude in m/s^2, period in s;
    heave_amplitude (m/s^2) and heave_period (s) of the vertical sine added to any kind; edge (s):
    the edge duration of 'smooth_square'; sway_amplitude (m/s^2) and sway_period (s) of the
    sideways sine (3-D plant only).
    """
    return Profile(kind, amplitude, period, heave_amplitude, heave_period, edge, sway_amplitude,
                   sway_period)
