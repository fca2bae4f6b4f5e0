"""
Closed loop of plant, sensors, estimator and controller without ROS.

The loop follows the sampling convention of docs/architecture.md: at t_k = k / rate_hz the plant
truth is taken with the effort held since t_{k-1} (u_{k-1}), the sensors sample it, the estimator
and the controller answer, and the answer u_k is held over [t_k, t_{k+1}) in `substeps` RK4 steps.
The run stops early when the plant reaches the ground or the controller latches FALLEN.
"""

from dataclasses import dataclass, field
import math

import numpy as np

from vdi_controller.adaptive import make_controller
from vdi_controller.adaptive import STATUS_FALLEN
from vdi_estimator import make_estimator
from vdi_sim.plant import Plant
from vdi_sim.plant import PlantParams
from vdi_sim.sensors import DEFAULT_ACCEL_NOISE_DENSITY
from vdi_sim.sensors import DEFAULT_GYRO_NOISE_DENSITY
from vdi_sim.sensors import Geometry
from vdi_sim.sensors import SensorSimulator

TRUTH_FIELDS = ('beta', 'omega', 'omega_dot', 'theta', 'phi', 'g_tilde', 'base_position',
                'base_velocity', 'base_acceleration', 'effort')
ESTIMATE_FIELDS = ('status', 'theta', 'theta_dot', 'theta_ddot', 'g_tilde', 'phi', 'beta',
                   'theta_variance', 'beta_variance')
CONTROL_FIELDS = ('effort', 'effort_unsaturated', 'saturated', 'error', 'filtered_error',
                  'status')


@dataclass(frozen=True)
class Scenario:
    """
    One closed-loop run; angles in rad, SI units.

    base_profile: callable t -> (a_h, a_z) (vdi_sim.profiles.make_profile), None for a base at
    rest. controller: keyword arguments of make_controller (ROS parameter names, e.g. alpha,
    effort_limit, acceleration_target). estimator: keyword arguments of the estimator (geometry
    and gravity default to the scenario's). estimator_told_effort: whether the estimator gets
    the effort held before each sample, as the node does from the effort topic (False: as a node
    that no controller sends it to). settle_band: half-width of the band for
    settle_time. steady_after: start of the window of steady_rms, None for the second half of
    the run.
    """

    mode: str = 'torque'
    initial_beta: float = math.radians(10.0)
    initial_omega: float = 0.0
    duration: float = 10.0
    rate_hz: float = 100.0
    substeps: int = 4
    plant: PlantParams = PlantParams()
    geometry: Geometry = Geometry()
    accel_noise_density: float = DEFAULT_ACCEL_NOISE_DENSITY
    gyro_noise_density: float = DEFAULT_GYRO_NOISE_DENSITY
    gyro_bias: float = 0.0
    seed: int = 0
    base_profile: object = None
    controller: dict = field(default_factory=dict)
    estimator_mode: str = 'closed_form'
    estimator: dict = field(default_factory=dict)
    estimator_told_effort: bool = True
    settle_band: float = math.radians(0.5)
    steady_after: float = None

    @property
    def regulated(self):
        """Return the truth field the controller regulates: 'theta', or 'beta' if upright."""
        upright = (self.mode == 'acceleration'
                   and self.controller.get('acceleration_target') == 'upright')
        return 'beta' if upright else 'theta'


@dataclass(frozen=True)
class ClosedLoopResult:
    """
    Per-sample arrays of one run and its summary.

    truth: TRUTH_FIELDS of the plant at each sample, its effort being the one held before it;
    estimate: ESTIMATE_FIELDS; control: CONTROL_FIELDS of the controller's answer; theta_hat:
    (samples, parameters). settle_time: first time after which the regulated angle stays within
    the settle band to the end (inf if it does not end inside or the body fell); steady_rms: RMS
    of the regulated angle from steady_after on (rad); peak_effort: max |effort|.
    """

    scenario: Scenario
    t: np.ndarray
    truth: dict
    estimate: dict
    control: dict
    theta_hat: np.ndarray
    fell: bool
    settle_time: float
    steady_rms: float
    peak_effort: float
    effort_min: float
    effort_max: float

    @property
    def effort(self):
        """Return the applied effort per sample."""
        return self.control['effort']

    @property
    def saturated(self):
        """Return the saturation flag per sample."""
        return self.control['saturated']

    @property
    def regulated(self):
        """Return the regulated angle (truth) per sample."""
        return self.truth[self.scenario.regulated]


def settle_time(t, angle, band, fell=False):
    """Return the first time after which |angle| <= band up to the end (inf if not, or fell)."""
    outside = np.abs(angle) > band
    if fell or outside[-1]:
        return math.inf
    if not outside.any():
        return float(t[0])
    return float(t[np.flatnonzero(outside)[-1] + 1])


def run_closed_loop(scenario, controller=None):
    """
    Run the scenario; return a ClosedLoopResult.

    controller: any object with update(t, estimate) and reset(), instead of the one built from
    scenario.controller (tests use it for laws the production API does not offer).
    """
    params = scenario.plant
    plant = Plant(params, scenario.mode, scenario.base_profile, scenario.initial_beta,
                  scenario.initial_omega)
    sensors = SensorSimulator(scenario.geometry, params.gravity, scenario.rate_hz,
                              scenario.accel_noise_density, scenario.gyro_noise_density,
                              scenario.gyro_bias, scenario.seed)
    # The estimator's own geometry and gravity where given, as its node would have them. It is
    # told the actuation and (unless the scenario says not) the effort held before each sample,
    # as the node is by the effort topic (FusedEstimator models the effort's steps, β is told
    # the force in acceleration mode).
    estimator = make_estimator(scenario.estimator_mode, **{
        'geometry': scenario.geometry, 'gravity': params.gravity, 'actuation': scenario.mode,
        **scenario.estimator})
    if controller is None:
        controller = make_controller(scenario.mode, **scenario.controller)
    else:
        controller.reset()
    dt = 1.0 / scenario.rate_hz
    samples = int(round(scenario.duration * scenario.rate_hz)) + 1
    times, truths, estimates, controls, theta_hats = [], [], [], [], []
    effort = 0.0
    told = scenario.estimator_told_effort
    fell = False
    for k in range(samples):
        t = k * dt
        truth = plant.truth(effort)
        readings = sensors.sample(truth)
        estimate = estimator.update(t, readings.front, readings.rear, readings.gyro[1],
                                    readings.accel_variance, readings.gyro_variance,
                                    applied_effort=effort if told else None)
        output = controller.update(t, estimate)
        times.append(t)
        truths.append(tuple(getattr(truth, name) for name in TRUTH_FIELDS))
        estimates.append(tuple(getattr(estimate, name) for name in ESTIMATE_FIELDS))
        controls.append(tuple(getattr(output, name) for name in CONTROL_FIELDS))
        theta_hats.append(output.theta_hat)
        if truth.fallen or output.status == STATUS_FALLEN:
            fell = True
            break
        effort = output.effort
        plant.step(effort, dt, scenario.substeps)
    return _result(scenario, times, truths, estimates, controls, theta_hats, fell)


def _columns(rows, names):
    table = np.array(rows, dtype=float).reshape(len(rows), len(names))
    return {name: table[:, i] for i, name in enumerate(names)}


def _result(scenario, times, truths, estimates, controls, theta_hats, fell):
    t = np.array(times)
    truth = _columns(truths, TRUTH_FIELDS)
    estimate = _columns(estimates, ESTIMATE_FIELDS)
    control = _columns(controls, CONTROL_FIELDS)
    control['saturated'] = control['saturated'].astype(bool)
    angle = truth[scenario.regulated]
    steady_after = (0.5 * scenario.duration if scenario.steady_after is None
                    else scenario.steady_after)
    steady = t >= steady_after
    effort = control['effort']
    return ClosedLoopResult(
        scenario=scenario, t=t, truth=truth, estimate=estimate, control=control,
        theta_hat=np.array(theta_hats, dtype=float), fell=fell,
        settle_time=settle_time(t, angle, scenario.settle_band, fell),
        steady_rms=float(np.sqrt(np.mean(angle[steady] ** 2))) if steady.any() else math.nan,
        peak_effort=float(np.max(np.abs(effort))), effort_min=float(effort.min()),
        effort_max=float(effort.max()))
