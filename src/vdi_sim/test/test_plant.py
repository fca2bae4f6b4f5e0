"""Plant dynamics against analytic solutions and an independent Newton-Euler model."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vdi_sim.plant import Plant, PlantParams

CONSERVATIVE = PlantParams(damping=0.0, fall_angle=math.inf)


def run(plant, effort, dt, steps, substeps=1):
    """Step the plant; return arrays t, beta, omega, base_position, base_velocity (with t=0)."""
    rows = [(plant.t, plant.beta, plant.omega, plant.base_position, plant.base_velocity)]
    for _ in range(steps):
        plant.step(effort, dt, substeps)
        rows.append((plant.t, plant.beta, plant.omega, plant.base_position, plant.base_velocity))
    return np.array(rows).T


def body_to_world(beta):
    """Return the rotation whose columns are x_b, y_b, z_b in world coordinates."""
    c, s = math.cos(beta), math.sin(beta)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def newton_euler(params, beta, omega, omega_dot, a_h, a_z, torque):
    """
    Return (force of the base on the body at O, Euler residual about the centre of mass).

    Written from rigid-body kinematics with cross products, independent of the plant's formulas.
    """
    r_com = body_to_world(beta) @ np.array([0.0, 0.0, params.com_distance])
    rate = np.array([0.0, omega, 0.0])
    rate_dot = np.array([0.0, omega_dot, 0.0])
    a_com = (np.array([a_h, 0.0, a_z]) + np.cross(rate_dot, r_com)
             + np.cross(rate, np.cross(rate, r_com)))
    joint_force = params.mass * (a_com - np.array([0.0, 0.0, -params.gravity]))
    moment = np.cross(-r_com, joint_force)[1] - params.damping * omega + torque
    return joint_force, params.inertia_com * omega_dot - moment


def reference_torque_mode(params, beta, omega, a_h, a_z, torque):
    """Return omega_dot with the base acceleration prescribed (the residual is affine in it)."""
    at_zero = newton_euler(params, beta, omega, 0.0, a_h, a_z, torque)[1]
    at_one = newton_euler(params, beta, omega, 1.0, a_h, a_z, torque)[1]
    return -at_zero / (at_one - at_zero)


def reference_force_mode(params, beta, omega, a_z, force):
    """Return (omega_dot, a_h) of a massless base: the body's joint force balances F_C."""
    def residual(omega_dot, a_h):
        joint_force, euler = newton_euler(params, beta, omega, omega_dot, a_h, a_z, 0.0)
        return np.array([joint_force[0] - force, euler])

    at_zero = residual(0.0, 0.0)
    jacobian = np.column_stack((residual(1.0, 0.0) - at_zero, residual(0.0, 1.0) - at_zero))
    omega_dot, a_h = np.linalg.solve(jacobian, -at_zero)
    return omega_dot, a_h


def test_energy_conserved_without_damping_or_torque():
    # Starts at 0.5 rad and swings through the bottom (fall disabled): large-angle motion.
    t, beta, omega, _, _ = run(Plant(CONSERVATIVE, beta=0.5), 0.0, 0.01, 1000, substeps=4)
    p = CONSERVATIVE
    energy = 0.5 * p.inertia_base * omega ** 2 + p.mass * p.gravity * p.com_distance * np.cos(beta)
    assert t[-1] == pytest.approx(10.0)
    assert np.ptp(beta) > 3.0
    assert np.max(np.abs(energy - energy[0])) < 1e-6 * abs(energy[0])


def test_upright_growth_rate():
    p = CONSERVATIVE
    t, beta, _, _, _ = run(Plant(p, beta=1e-6), 0.0, 0.01, 400, substeps=2)
    late = t >= 2.0  # cosh(rate t) ~ exp(rate t) / 2 there, beta still below 0.02 rad
    rate = np.polyfit(t[late], np.log(beta[late]), 1)[0]
    assert rate == pytest.approx(math.sqrt(p.mass * p.gravity * p.com_distance / p.inertia_base),
                                 rel=1e-2)


def crossings(t, signal):
    """Return the interpolated times where signal crosses zero upwards."""
    index = np.nonzero((signal[:-1] < 0.0) & (signal[1:] >= 0.0))[0]
    fraction = -signal[index] / (signal[index + 1] - signal[index])
    return t[index] + fraction * (t[index + 1] - t[index])


def test_hanging_damped_small_oscillation():
    # Fall disabled so the body can hang at beta = pi: a damped pendulum with
    # omega_0^2 = m g r_C / I_O and decay rate K_d / (2 I_O).
    p = PlantParams(damping=20.0, fall_angle=math.inf)
    t, beta, _, _, _ = run(Plant(p, beta=math.pi + 1e-3), 0.0, 1e-3, 20000)
    natural = math.sqrt(p.mass * p.gravity * p.com_distance / p.inertia_base)
    decay = p.damping / (2 * p.inertia_base)
    period = 2 * math.pi / math.sqrt(natural ** 2 - decay ** 2)
    deviation = beta - math.pi
    assert np.mean(np.diff(crossings(t, deviation))) == pytest.approx(period, rel=1e-4)
    peaks = np.nonzero((np.abs(deviation[1:-1]) > np.abs(deviation[:-2]))
                       & (np.abs(deviation[1:-1]) >= np.abs(deviation[2:])))[0] + 1
    assert len(peaks) >= 10
    slope = np.polyfit(t[peaks], np.log(np.abs(deviation[peaks])), 1)[0]
    assert slope == pytest.approx(-decay, rel=1e-2)


def test_torque_balances_gravity_and_pushes_forward():
    p = PlantParams()
    beta0 = 0.2
    holding = -p.mass * p.gravity * p.com_distance * math.sin(beta0)
    _, beta, omega, _, _ = run(Plant(p, beta=beta0), holding, 0.01, 100)
    assert np.max(np.abs(beta - beta0)) < 1e-9 and np.max(np.abs(omega)) < 1e-9
    _, beta, _, _, _ = run(Plant(p, beta=0.0), 50.0, 0.01, 10)
    assert beta[-1] > 0.0


def test_constant_base_acceleration_equilibrium_on_the_dea():
    p = PlantParams()
    a_h, a_z = 2.0, 0.5
    phi = math.atan2(a_h, p.gravity + a_z)
    plant = Plant(p, 'torque', lambda t: (a_h, a_z), beta=phi)
    t, beta, omega, position, velocity = run(plant, 0.0, 0.01, 100)
    assert np.max(np.abs(beta - phi)) < 1e-9 and np.max(np.abs(omega)) < 1e-9
    np.testing.assert_allclose(velocity, a_h * t, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(position, 0.5 * a_h * t ** 2, rtol=0.0, atol=1e-9)
    truth = plant.truth(0.0)
    assert truth.phi == pytest.approx(phi, abs=1e-15)
    assert truth.theta == pytest.approx(0.0, abs=1e-9)
    assert truth.g_tilde == pytest.approx(math.hypot(a_h, p.gravity + a_z), rel=1e-15)
    assert truth.omega_dot == pytest.approx(0.0, abs=1e-9)
    # Upright on a base accelerating forward, the body is behind the DEA and falls backwards.
    _, beta, _, _, _ = run(Plant(p, 'torque', lambda t: (a_h, a_z)), 0.0, 0.01, 50)
    assert beta[-1] < -0.05


def random_states(seed, count=50):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (rng.uniform(-1.5, 1.5), rng.uniform(-4.0, 4.0), rng.uniform(-6.0, 6.0),
               rng.uniform(-4.0, 4.0), rng.uniform(-2000.0, 2000.0))


def test_torque_mode_matches_newton_euler():
    p = PlantParams(damping=3.0)
    for beta, omega, a_h, a_z, torque in random_states(seed=5):
        truth = Plant(p, 'torque', lambda t: (a_h, a_z), beta, omega).truth(torque)
        expected = reference_torque_mode(p, beta, omega, a_h, a_z, torque)
        assert truth.omega_dot == pytest.approx(expected, rel=1e-9, abs=1e-9)
        assert (truth.base_acceleration, truth.base_vertical_acceleration) == (a_h, a_z)


def test_acceleration_mode_matches_newton_euler():
    p = PlantParams(damping=3.0)
    for beta, omega, _, a_z, force in random_states(seed=6):
        truth = Plant(p, 'acceleration', lambda t: (0.0, a_z), beta, omega).truth(force)
        omega_dot, a_h = reference_force_mode(p, beta, omega, a_z, force)
        assert truth.omega_dot == pytest.approx(omega_dot, rel=1e-9, abs=1e-9)
        assert truth.base_acceleration == pytest.approx(a_h, rel=1e-9, abs=1e-9)
        assert truth.base_vertical_acceleration == a_z


def horizontal_momentum(p, beta, omega, velocity):
    return p.mass * (velocity + p.com_distance * np.cos(beta) * omega)


def test_acceleration_mode_conserves_energy_and_momentum_when_free():
    p = CONSERVATIVE
    # Through the bottom A = I_C and |omega| ~ 13 rad/s: 1.25 ms substeps keep RK4 close enough.
    _, beta, omega, _, velocity = run(Plant(p, 'acceleration', beta=0.3), 0.0, 0.005, 1000,
                                      substeps=4)
    com_velocity_sq = ((velocity + p.com_distance * np.cos(beta) * omega) ** 2
                       + (p.com_distance * np.sin(beta) * omega) ** 2)
    energy = (0.5 * p.mass * com_velocity_sq + 0.5 * p.inertia_com * omega ** 2
              + p.mass * p.gravity * p.com_distance * np.cos(beta))
    assert np.ptp(beta) > 3.0
    assert np.max(np.abs(energy - energy[0])) < 1e-6 * abs(energy[0])
    momentum_scale = p.mass * p.com_distance * np.max(np.abs(omega))
    assert np.max(np.abs(horizontal_momentum(p, beta, omega, velocity))) < 1e-6 * momentum_scale


def test_acceleration_mode_force_changes_momentum_at_rate_f():
    p = PlantParams(fall_angle=math.inf)
    force = 300.0
    t, beta, omega, _, velocity = run(Plant(p, 'acceleration', beta=0.05), force, 0.005, 400,
                                      substeps=2)
    np.testing.assert_allclose(horizontal_momentum(p, beta, omega, velocity), force * t,
                               rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize('a_z', [0.0, 1.5])
def test_acceleration_mode_linearized_growth_rate(a_z):
    # Near beta = 0 the massless-base plant is I_C beta'' = m (g + a_z) r_C beta.
    p = CONSERVATIVE
    plant = Plant(p, 'acceleration', lambda t: (0.0, a_z), beta=1e-8)
    t, beta, _, _, _ = run(plant, 0.0, 0.005, 400, substeps=2)
    late = t >= 1.0
    rate = np.polyfit(t[late], np.log(beta[late]), 1)[0]
    expected = math.sqrt(p.mass * (p.gravity + a_z) * p.com_distance / p.inertia_com)
    assert rate == pytest.approx(expected, rel=1e-2)


def sway(t):
    return 1.2 * math.sin(2 * math.pi * t / 1.7), 0.6 * math.sin(2 * math.pi * t / 0.9)


def heave_only(t):
    return 0.0, sway(t)[1]


def reference_trajectory(p, actuation, effort, beta0, duration):
    def rates(t, state):
        beta, omega, _, velocity = state
        a_h, a_z = sway(t)
        if actuation == 'torque':
            omega_dot = reference_torque_mode(p, beta, omega, a_h, a_z, effort)
        else:
            omega_dot, a_h = reference_force_mode(p, beta, omega, a_z, effort)
        return [omega, omega_dot, velocity, a_h]

    solution = solve_ivp(rates, (0.0, duration), [beta0, 0.0, 0.0, 0.0], method='DOP853',
                         rtol=1e-12, atol=1e-12)
    return solution.y[:, -1]


@pytest.mark.parametrize('actuation, profile, effort', [
    ('torque', sway, 40.0), ('acceleration', heave_only, 60.0)])
def test_rk4_converges_to_reference_at_fourth_order(actuation, profile, effort):
    p = PlantParams(fall_angle=math.inf)
    duration = 1.0
    reference = reference_trajectory(p, actuation, effort, 0.1, duration)
    errors = []
    for steps in (50, 100):
        final = run(Plant(p, actuation, profile, beta=0.1), effort, duration / steps, steps)
        errors.append(np.max(np.abs(final[1:, -1] - reference)))
    assert errors[1] < 1e-5
    assert 12.0 < errors[0] / errors[1] < 20.0
    final = run(Plant(p, actuation, profile, beta=0.1), effort, 0.01, 100, substeps=4)
    assert np.max(np.abs(final[1:, -1] - reference)) < 1e-8


@pytest.mark.parametrize('actuation', ['torque', 'acceleration'])
@pytest.mark.parametrize('beta0', [0.1, -0.1])
def test_fall_latches_and_freezes(actuation, beta0):
    p = PlantParams()
    plant = Plant(p, actuation, beta=beta0)
    h = 1e-3
    for _ in range(1000):
        plant.step(0.0, 0.01, substeps=10)
        if plant.fallen:
            break
    assert plant.fallen
    # Integration stopped at the first substep past the ground (|omega| < 10 rad/s here), the
    # same state as when stepping one substep at a time.
    assert p.fall_angle <= abs(plant.beta) < p.fall_angle + 10.0 * h
    assert math.copysign(1.0, plant.beta) == math.copysign(1.0, beta0)
    fine = Plant(p, actuation, beta=beta0)
    while not fine.fallen:
        fine.step(0.0, h)
    assert plant.beta == pytest.approx(fine.beta, abs=1e-12)
    assert plant.base_position == pytest.approx(fine.base_position, abs=1e-12)
    frozen = (plant.beta, plant.base_position)
    t_fall = plant.t
    for _ in range(100):
        plant.step(500.0, 0.01, substeps=3)
    assert plant.fallen
    assert (plant.beta, plant.base_position) == frozen
    assert (plant.omega, plant.base_velocity) == (0.0, 0.0)
    assert plant.t == pytest.approx(t_fall + 1.0)
    truth = plant.truth(500.0)
    assert truth.fallen and truth.omega_dot == 0.0 and truth.theta == truth.beta
    assert truth.g_tilde == p.gravity
    plant.reset(0.0, 0.0)
    assert not plant.fallen and plant.t == 0.0 and plant.base_position == 0.0


def test_truth_reports_the_state():
    plant = Plant(PlantParams(), 'torque', sway, beta=0.2, omega=-0.1)
    run(plant, 10.0, 0.01, 37)
    truth = plant.truth(10.0)
    assert (truth.t, truth.beta, truth.omega) == (plant.t, plant.beta, plant.omega)
    assert (truth.base_position, truth.base_velocity) == (plant.base_position,
                                                          plant.base_velocity)
    assert (truth.base_acceleration, truth.base_vertical_acceleration) == sway(plant.t)
    assert truth.theta == truth.beta - truth.phi
    assert truth.effort == 10.0 and not truth.fallen


@pytest.mark.parametrize('call, name', [
    (lambda plant: plant.step(math.nan, 0.01), 'effort'),
    (lambda plant: plant.step(math.inf, 0.01), 'effort'),
    (lambda plant: plant.truth(-math.inf), 'effort'),
    (lambda plant: plant.reset(math.nan, 0.0), 'beta'),
    (lambda plant: plant.reset(0.0, math.inf), 'omega'),
    (lambda plant: plant.reset(2.0, 0.0), 'fall_angle'),
    (lambda plant: plant.step(0.0, 0.0), 'dt'),
    (lambda plant: plant.step(0.0, math.nan), 'dt'),
    (lambda plant: plant.step(0.0, 0.01, 0), 'substeps'),
    (lambda plant: plant.step(0.0, 0.01, 1.5), 'substeps'),
    (lambda plant: plant.step(0.0, 0.01, True), 'substeps'),
])
def test_bad_input_rejected_naming_the_quantity(call, name):
    plant = Plant(PlantParams(), beta=0.1)
    with pytest.raises(ValueError, match=name):
        call(plant)
    assert (plant.t, plant.beta, plant.omega) == (0.0, 0.1, 0.0)


def test_overflowing_step_is_rejected_and_discarded():
    plant = Plant(PlantParams(fall_angle=math.inf), beta=0.1)
    with pytest.raises(ValueError, match='non-finite'):
        plant.step(1e308, 1e6)
    assert (plant.t, plant.beta, plant.omega, plant.base_velocity) == (0.0, 0.1, 0.0, 0.0)


@pytest.mark.parametrize('actuation, profile, name', [
    ('torque', lambda t: (math.nan, 0.0), 'profile'),
    ('acceleration', lambda t: (0.0, math.inf), 'profile'),
    ('acceleration', lambda t: (1.0, 0.0), 'acceleration mode'),
])
def test_bad_profile_rejected(actuation, profile, name):
    plant = Plant(PlantParams(), actuation, profile)
    with pytest.raises(ValueError, match=name):
        plant.step(0.0, 0.01)


def test_unknown_actuation_and_bad_initial_state():
    with pytest.raises(ValueError, match='actuation'):
        Plant(PlantParams(), 'force')
    with pytest.raises(ValueError, match='beta'):
        Plant(PlantParams(), beta=math.nan)


@pytest.mark.parametrize('field, value', [
    ('mass', 0.0), ('mass', math.nan), ('com_distance', -1.0), ('inertia_com', math.inf),
    ('damping', -0.1), ('gravity', 0.0), ('fall_angle', 0.0), ('fall_angle', math.nan)])
def test_params_validated(field, value):
    with pytest.raises(ValueError, match=field):
        PlantParams(**{field: value})


def test_default_params_are_table_one_with_uniform_rod():
    p = PlantParams()
    assert p.inertia_com == pytest.approx(85.0 * 1.8 ** 2 / 12)
    assert p.inertia_base == pytest.approx(22.95 + 85.0 * 1.25 ** 2)
