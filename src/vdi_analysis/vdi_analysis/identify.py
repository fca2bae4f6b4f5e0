"""
identify: the plant's Θ from recorded inclination and effort, with 95% intervals.

usage: identify BAG [BAG ...] --mode torque|acceleration -o learned.yaml [--fix NAME=VALUE]

The regression (vdi-model.md sections 4-6). At sample k the accelerometers see the effort held
since t_{k-1}, u_{k-1} (the sampling convention), and the dynamics hold at that instant exactly:

    torque:        u_{k-1} = K_d ω_k − m r_C g̃_k sin θ_k + I_O ω̇_k
                   Θ = [K_d, m r_C, I_O],  x_k = [ω_k, −g̃_k sin θ_k, ω̇_k]
    acceleration:  cos β_k F_{k-1} = −(K_d/r_C) ω − (I_C/r_C) ω̇ + m g sin β
                                     − m r_C (sin² β ω̇ + sin β cos β ω²)      (at k)
                   Θ = [K_d/r_C, I_C/r_C, m, m r_C]

(the acceleration form is A β̈ = ... of section 4 divided by r_C), i.e. y_k = x_k Θ with ω the
gyro rate (theta_dot), ω̇ the closed form's −ζ1z/d (theta_ddot), θ, g̃ and β the estimate's.

Errors in the variables. The regressors are measured: x_k = x°_k + n_k, and y_k = x°_k Θ holds
for the true x°_k, so y_k = x_k Θ + ε_k with ε_k = −n_k Θ. In the closed form θ and ω̇ share the
ζ1z noise (S = g̃ sin θ = −ζ2x − (l/d) ζ1z, ω̇ = −ζ1z/d), so n_k is strongly correlated across
the columns and with ε_k: plain least squares, Θ_LS = Θ − (XᵀX)⁻¹ Xᵀ N Θ, converges to
Θ − E[xᵀx]⁻¹ E[nᵀn] Θ ≠ Θ. For a 10 s recovery from 10° the noise covariance of
x = [ω, −S, ω̇] is comparable with the signal's in the ω and S directions (K_d 3-4x too large,
m r_C −5 %, measured).

Instrumental variables remove the bias. n_k depends on the noise of sample k only, which is
white; anything measured up to sample k−1 (x_{k-1}, x_{k-2}, and the efforts u_{k-1}, u_{k-2},
the controller's answers to them) is independent of it, so E[z_kᵀ ε_k] = 0 for
z_k = [x_{k-1}, u_{k-1}, x_{k-2}, u_{k-2}], while z_k is strongly correlated with x_k (a 10-20 ms
lag of a smooth motion; u_{k-1} drives ω̇_k). Two-stage least squares with W = (ZᵀZ)⁻¹:

    Θ_IV = (XᵀZ W ZᵀX)⁻¹ XᵀZ W Zᵀ y = Θ + (XᵀZ W ZᵀX)⁻¹ XᵀZ W Zᵀ ε  →  Θ

(Zᵀε / N → 0, ZᵀX / N → E[zᵀx°] of full column rank). The efforts make the first stage much
sharper than x_{k-1} alone: the intervals of m r_C and I_O are about half as wide. The ε_k are
independent across k (each a function of its own sample's noise), so the covariance is the
sandwich B (Σ_k ε_k² z_kᵀ z_k) Bᵀ, B = (XᵀZ W ZᵀX)⁻¹ XᵀZ W, with the residuals for ε (robust to
noise that depends on the state); the 95% interval is ±1.96 σ. Samples k−2, k−1, k are used
where all three estimates are usable, the stamps are nominal periods apart and the efforts are
known (u_{k-1} is the effort stamped t_{k-1}); each bag contributes its own rows. In
acceleration mode β is the GravityAngleFilter's, whose error is not white: its slow part is
shared by the instruments, so that mode's intervals are optimistic while the base accelerates.

Excitation. A parameter is identified when its 95% half-width is at most `max_relative_interval`
(default 0.5) of its estimate; otherwise identify refuses with the figures (more excited or
longer recordings, or `--fix NAME=VALUE` for a parameter known otherwise). The limit that
matters is K_d. Its signal K_d ω is ~1 N m against an equation noise of
σ_ε ≈ |I_O − m r_C l| σ_ω̇ ≈ 3.7 N m a sample (datasheet noise, 100 Hz); with Σ ω_k² ≈ 4 rad²/s²
for one recovery from 10° its σ is ≈ σ_ε / √Σω² ≈ 1-2 N m s/rad (measured: 0.4-0.7 of K_d).
The gyro does not help much: its ω carries the momentum only to I_O σ_ω ≈ 0.3 N m s a sample,
against a whole damping impulse K_d Δβ ≈ 0.35 N m s. I_O and m r_C come out within ~1 %
(95% half-widths 0.2-0.4 % and 0.6-1.4 %).

learned.yaml is a controller parameter file (load it after config/vdi.yaml):
/**/vdi_controller → ros__parameters → torque|acceleration → theta_hat_initial = Θ in the
spec's order; the intervals, excitation and fit quality are written beside it as comments.
"""

import argparse
from dataclasses import dataclass
import math
import sys

import numpy as np
from vdi_common.actuation import ACTUATIONS
from vdi_controller.parameters import mode_parameter_document
from vdi_estimator.estimate import STATUS_INVALID
import yaml

PARAMETER_NAMES = {'torque': ('K_d', 'm_r_C', 'I_O'),
                   'acceleration': ('K_d/r_C', 'I_C/r_C', 'm', 'm_r_C')}
Z95 = 1.959963984540054
MIN_ROWS_PER_PARAMETER = 20


@dataclass(frozen=True)
class Recording:
    """
    One run's samples: times (s), the estimate's fields and the effort held before each sample.

    effort_before[k] is u_{k-1} (NaN where unknown, e.g. k = 0); usable[k] is False where the
    estimate cannot be used (INVALID, a hold).
    """

    t: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    theta_ddot: np.ndarray
    g_tilde: np.ndarray
    beta: np.ndarray
    effort_before: np.ndarray
    usable: np.ndarray

    @classmethod
    def from_arrays(cls, t, theta, theta_dot, theta_ddot, g_tilde, effort_before, beta=None,
                    usable=None):
        """Build a Recording from arrays of equal length (beta: acceleration mode only)."""
        t = np.asarray(t, dtype=float)

        def column(values, fill=math.nan):
            array = np.full(t.shape, fill) if values is None else np.asarray(values, dtype=float)
            if array.shape != t.shape:
                raise ValueError(f'every series needs {t.size} samples, got {array.shape}')
            return array

        return cls(t, column(theta), column(theta_dot), column(theta_ddot), column(g_tilde),
                   column(beta), column(effort_before),
                   np.ones(t.shape, dtype=bool) if usable is None
                   else np.asarray(usable, dtype=bool))

    @classmethod
    def from_harness(cls, result):
        """Build a Recording from a harness ClosedLoopResult (its estimate and efforts)."""
        estimate = result.estimate
        before = np.concatenate(([math.nan], result.effort[:-1]))
        return cls.from_arrays(result.t, estimate['theta'], estimate['theta_dot'],
                               estimate['theta_ddot'], estimate['g_tilde'], before,
                               estimate['beta'], estimate['status'] != STATUS_INVALID)

    @classmethod
    def from_run(cls, run):
        """Build a Recording from a runs.Run: Inclination samples, efforts matched by stamp."""
        if 'estimate' not in run or 'effort' not in run:
            raise ValueError(f'{run.name}: needs the inclination and effort topics')
        estimate, effort = run['estimate'], run['effort']
        by_stamp = dict(zip(effort['stamp'].tolist(), effort['effort'].tolist()))
        stamps = estimate['stamp'].tolist()
        # The controller stamps its answer with the inclination's stamp: u_{k-1} is the effort
        # stamped like sample k-1.
        before = [math.nan] + [by_stamp.get(s, math.nan) for s in stamps[:-1]]
        return cls.from_arrays(estimate['t'], estimate['theta'], estimate['theta_dot'],
                               estimate['theta_ddot'], estimate['g_tilde'], before,
                               estimate['beta'], estimate['status'] != STATUS_INVALID)


def regression(mode, recording, gravity=9.81):
    """Return (y, X) of every sample of the recording (rows NaN where a value is missing)."""
    omega, omega_dot = recording.theta_dot, recording.theta_ddot
    if mode == 'torque':
        s = recording.g_tilde * np.sin(recording.theta)
        return recording.effort_before, np.column_stack((omega, -s, omega_dot))
    if mode == 'acceleration':
        s, c = np.sin(recording.beta), np.cos(recording.beta)
        return c * recording.effort_before, np.column_stack((
            -omega, -omega_dot, gravity * s, -(s * s * omega_dot + s * c * omega * omega)))
    raise ValueError(f'mode must be one of {ACTUATIONS}, got {mode!r}')


def instrument_rows(mode, recording, gravity=9.81):
    """Return (y_k, x_k, z_k) of the usable samples of the recording (see module docstring)."""
    y, x = regression(mode, recording, gravity)
    t = recording.t
    if t.size < 3:
        return y[:0], x[:0], np.zeros((0, 2 * x.shape[1] + 2))
    period = np.median(np.diff(t))
    usable = (recording.usable & np.isfinite(x).all(axis=1) & np.isfinite(y)
              & np.isfinite(recording.effort_before))
    regular = np.abs(np.diff(t) - period) < 0.25 * period
    rows = usable[2:] & usable[1:-1] & usable[:-2] & regular[1:] & regular[:-1]
    u = recording.effort_before[:, None]
    z = np.hstack((x[1:-1], u[2:], x[:-2], u[1:-1]))
    return y[2:][rows], x[2:][rows], z[rows]


@dataclass(frozen=True)
class Identification:
    """Θ with its covariance and fit figures; refusals lists why the data cannot identify Θ."""

    mode: str
    names: tuple
    theta: np.ndarray
    covariance: np.ndarray
    fixed: dict
    samples: int
    residual_rms: float
    excitation: np.ndarray      # |Θ_i| / σ_i (inf for a fixed parameter)
    refusals: tuple

    @property
    def standard_error(self):
        """Return σ of each element (0 for a fixed one)."""
        return np.sqrt(np.diag(self.covariance))

    @property
    def interval(self):
        """Return the 95% intervals, shape (P, 2)."""
        half = Z95 * self.standard_error
        return np.column_stack((self.theta - half, self.theta + half))


def identify(mode, recordings, gravity=9.81, fixed=None, max_relative_interval=0.5):
    """
    Return the Identification of Θ from the recordings (instrumental variables, see module).

    fixed: {name: value} of parameters known otherwise (PARAMETER_NAMES of the mode); they are
    moved to the left-hand side and reported with zero variance.
    """
    if mode not in PARAMETER_NAMES:
        raise ValueError(f'mode must be one of {ACTUATIONS}, got {mode!r}')
    names = PARAMETER_NAMES[mode]
    fixed = dict(fixed or {})
    unknown = set(fixed) - set(names)
    if unknown:
        raise ValueError(f'unknown parameters {sorted(unknown)}: {mode} mode has {names}')
    parts = [instrument_rows(mode, r, gravity) for r in recordings]
    y = np.concatenate([p[0] for p in parts])
    x = np.concatenate([p[1] for p in parts])
    z = np.concatenate([p[2] for p in parts])
    free = [i for i, name in enumerate(names) if name not in fixed]
    held = [i for i, name in enumerate(names) if name in fixed]
    theta = np.array([fixed.get(name, math.nan) for name in names], dtype=float)
    y_free = y - x[:, held] @ theta[held]
    covariance = np.zeros((len(names), len(names)))
    refusals = []
    needed = MIN_ROWS_PER_PARAMETER * max(len(free), 1)
    if len(y) < needed:
        refusals.append(f'{len(y)} usable samples, need at least {needed}')
    residual_rms = math.nan
    if free and not refusals:
        xf = x[:, free]
        weight = np.linalg.pinv(z.T @ z)
        projected = xf.T @ z @ weight          # X^T Z W
        normal = projected @ z.T @ xf
        if np.linalg.cond(normal) > 1e12:
            refusals.append('the regressors are collinear in these data (nothing moved?)')
        else:
            gain = np.linalg.solve(normal, projected)   # B = (X^T Z W Z^T X)^-1 X^T Z W
            theta[free] = gain @ (z.T @ y_free)
            residual = y_free - xf @ theta[free]
            middle = (z * (residual ** 2)[:, None]).T @ z
            covariance[np.ix_(free, free)] = gain @ middle @ gain.T
            residual_rms = float(np.sqrt(np.mean(residual ** 2)))
    sigma = np.sqrt(np.diag(covariance))
    with np.errstate(divide='ignore', invalid='ignore'):
        excitation = np.where(sigma > 0.0, np.abs(theta) / sigma, math.inf)
    if not refusals:
        for i in free:
            half = Z95 * sigma[i]
            if not np.isfinite(theta[i]) or half > max_relative_interval * abs(theta[i]):
                refusals.append(
                    f'{names[i]} = {theta[i]:.4g} +- {half:.3g} (95%): the data do not excite '
                    f'it enough (interval above {max_relative_interval:g} of the value); record '
                    f'longer or more excited runs, or fix it (--fix {names[i]}=VALUE)')
    return Identification(mode, names, theta, covariance, fixed, len(y), residual_rms,
                          excitation, tuple(refusals))


def learned_parameters(identification):
    """Return the controller parameter file's mapping (theta_hat_initial of the mode)."""
    return mode_parameter_document(identification.mode,
                                   {'theta_hat_initial': list(identification.theta)})


def report_lines(identification):
    """Return the identification's figures as lines of text."""
    ident = identification
    lines = [f'{ident.mode} mode, {ident.samples} samples, residual RMS '
             f'{ident.residual_rms:.4g} ({"N m" if ident.mode == "torque" else "N"})']
    rows = zip(ident.names, ident.theta, ident.interval, ident.excitation)
    for name, value, (low, high), excitation in rows:
        if name in ident.fixed:
            lines.append(f'{name}: {value:.6g} (fixed)')
        else:
            lines.append(f'{name}: {value:.6g}, 95% [{low:.6g}, {high:.6g}], excitation '
                         f'|value|/sigma {excitation:.3g}')
    return lines


def write_learned(path, identification):
    """Write learned.yaml: the parameter file with the figures as comments beside Θ."""
    header = ['# identify: the plant parameters Theta of the controller, in the spec order '
              f'{list(identification.names)}', '# load after config/vdi.yaml']
    header += [f'#   {line}' for line in report_lines(identification)]
    with open(path, 'w') as stream:
        stream.write('\n'.join(header) + '\n')
        yaml.safe_dump(learned_parameters(identification), stream, default_flow_style=None,
                       sort_keys=False)


def parse_fixed(text):
    """Return (name, value) of 'NAME=VALUE'."""
    name, separator, value = text.partition('=')
    if not separator:
        raise argparse.ArgumentTypeError(f'expected NAME=VALUE, got {text!r}')
    return name, float(value)


def build_parser():
    parser = argparse.ArgumentParser(
        prog='identify', description=__doc__.split('\n\n')[0],
        epilog='Example: identify run.mcap --mode torque -o learned.yaml')
    parser.add_argument('bags', nargs='+', help='bags written by record (inclination, effort)')
    parser.add_argument('--mode', choices=ACTUATIONS, required=True)
    parser.add_argument('-o', '--output', required=True, help='learned parameter file')
    parser.add_argument('--fix', type=parse_fixed, action='append', default=[],
                        help='NAME=VALUE: a parameter known otherwise (names: torque '
                             f'{PARAMETER_NAMES["torque"]}, acceleration '
                             f'{PARAMETER_NAMES["acceleration"]})')
    parser.add_argument('--gravity', type=float, default=9.81)
    parser.add_argument('--max-relative-interval', type=float, default=0.5,
                        help='refuse a parameter whose 95%% half-width exceeds this fraction '
                             'of its value (default 0.5)')
    return parser


def main(argv=None):
    """Identify Θ from the bags of the command line; return the exit status."""
    from vdi_analysis.runs import load_run

    args = build_parser().parse_args(argv)
    try:
        runs = [load_run(path) for path in args.bags]
        for run in runs:
            if run.mode is not None and ACTUATIONS[run.mode] != args.mode:
                raise ValueError(f'{run.name} was recorded in {ACTUATIONS[run.mode]} mode')
        result = identify(args.mode, [Recording.from_run(run) for run in runs], args.gravity,
                          dict(args.fix), args.max_relative_interval)
    except ValueError as error:
        print(f'identify: {error}', file=sys.stderr)
        return 2
    for line in report_lines(result):
        print(line)
    if result.refusals:
        for reason in result.refusals:
            print(f'identify: refused: {reason}', file=sys.stderr)
        return 2
    write_learned(args.output, result)
    print(f'wrote {args.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
