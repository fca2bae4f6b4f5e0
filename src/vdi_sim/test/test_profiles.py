"""Base-acceleration profiles: each kind's definition, heave, sums, validation."""

import math

import numpy as np
import pytest
from vdi_sim.plant import Plant, PlantParams
from vdi_sim.profiles import make_profile, Profile, Sum

A, T, H, TH = 1.5, 4.0, 0.8, 3.0


def test_none_is_zero():
    profile = make_profile()
    for t in (0.0, 0.3, 7.0):
        assert profile(t) == (0.0, 0.0)


def test_step_switches_at_half_period():
    profile = make_profile('step', A, T)
    assert profile(0.0) == (0.0, 0.0)
    assert profile(T / 2 - 1e-9) == (0.0, 0.0)
    assert profile(T / 2) == (A, 0.0)
    assert profile(10 * T) == (A, 0.0)


def test_square_positive_first_half_negative_second():
    profile = make_profile('square', A, T)
    for cycle in range(3):
        start = cycle * T
        assert profile(start)[0] == A
        assert profile(start + 0.49 * T)[0] == A
        assert profile(start + 0.5 * T)[0] == -A
        assert profile(start + 0.99 * T)[0] == -A


def test_sine():
    profile = make_profile('sine', A, T)
    for t in (0.0, 0.37, T / 4, 2.9, 11.0):
        assert profile(t)[0] == pytest.approx(A * math.sin(2 * math.pi * t / T), abs=1e-15)
    assert profile(T / 4)[0] == pytest.approx(A, rel=1e-15)


@pytest.mark.parametrize('kind', ['none', 'step', 'square', 'sine'])
def test_heave_adds_vertical_sine_to_every_kind(kind):
    plain = make_profile(kind, A, T)
    heaving = make_profile(kind, A, T, heave_amplitude=H, heave_period=TH)
    for t in (0.0, 0.4, TH / 4, 2.6, 9.1):
        assert heaving(t)[0] == plain(t)[0]
        assert heaving(t)[1] == pytest.approx(H * math.sin(2 * math.pi * t / TH), abs=1e-15)


def test_sum_adds_components():
    square = make_profile('square', A, T)
    heave = make_profile('none', heave_amplitude=H, heave_period=TH)
    custom = lambda t: (0.25 * t, -0.5)  # noqa: E731 (any callable is a profile)
    total = Sum(square, heave, custom)
    for t in (0.1, 2.5, 5.3):
        expected = [sum(part(t)[i] for part in (square, heave, custom)) for i in (0, 1)]
        assert total(t) == pytest.approx(expected, abs=1e-15)
    assert Sum()(1.0) == (0.0, 0.0)


def test_smooth_square_is_the_square_with_raised_cosine_edges():
    edge = 0.05
    profile = make_profile('smooth_square', A, T, edge=edge)
    square = make_profile('square', A, T)
    t = np.arange(0.0, 3 * T, 1e-3)
    a_h = np.array([profile(tk)[0] for tk in t])
    # outside the edges (and before the first switch) it is the square wave
    into = t % (0.5 * T)
    plain = (t < 0.5 * T) | (into >= edge + 1e-9)
    assert np.array_equal(a_h[plain], [square(tk)[0] for tk in t[plain]])
    # inside: the raised cosine from the old level to the new one, 0 at mid-edge
    n = np.floor(t / (0.5 * T))
    new = np.where(n % 2 == 0, A, -A)
    edges = ~plain
    expected = new[edges] * (1.0 - 2.0 * (0.5 + 0.5 * np.cos(math.pi * into[edges] / edge)))
    np.testing.assert_allclose(a_h[edges], expected, rtol=0, atol=1e-12)
    assert profile(0.5 * T + 0.5 * edge)[0] == pytest.approx(0.0, abs=1e-12)
    # continuous: no step larger than the cosine's steepest slope allows on the 1 ms grid
    assert np.max(np.abs(np.diff(a_h))) <= A * math.pi / edge * 1e-3 * 1.0001


def test_repr_round_trips():
    profile = make_profile('sine', A, T, H, TH)
    assert eval(repr(Sum(profile)), {'Sum': Sum, 'Profile': Profile}).profiles[0].kind == 'sine'


@pytest.mark.parametrize('kwargs, name', [
    ({'kind': 'ramp'}, 'kind'),
    ({'amplitude': math.inf}, 'amplitude'),
    ({'period': 0.0}, 'period'),
    ({'period': -1.0}, 'period'),
    ({'heave_amplitude': math.nan}, 'heave_amplitude'),
    ({'heave_period': 0.0}, 'heave_period'),
    ({'edge': 0.0}, 'edge'),
    ({'kind': 'smooth_square', 'period': 0.1, 'edge': 0.06}, 'edge'),
])
def test_validation_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        make_profile(**kwargs)


def test_plant_base_follows_step_profile():
    # RK4 is exact on the constant pieces; the substep ending on the edge (t = 1 s, exact with
    # h = 2^-8 s) sees a_h = A in its last stage, i.e. A h / 6 of extra velocity.
    h = 2.0 ** -8
    plant = Plant(PlantParams(fall_angle=math.inf), 'torque', make_profile('step', A, 2.0))
    for _ in range(384):
        plant.step(0.0, 2 * h, substeps=2)
    elapsed = plant.t - 1.0
    edge = A * h / 6
    assert plant.base_velocity == pytest.approx(A * elapsed + edge, abs=1e-12)
    assert plant.base_position == pytest.approx(0.5 * A * elapsed ** 2 + edge * elapsed,
                                                abs=1e-9)
