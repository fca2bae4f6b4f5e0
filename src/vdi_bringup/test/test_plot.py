"""plot: figures from bags, and run summaries that equal an independent computation."""

import math

import pytest
from rclpy.serialization import serialize_message
from vdi_analysis.bag import BagWriter
from vdi_analysis.runs import load_run, run_summary, summarize
from vdi_bringup.plot import main
from vdi_msgs.msg import ControllerState, EffortCommand, Inclination, PendulumState

RATE = 100.0
SAMPLES = 1000
START = 100            # s, the stamps' origin: times in the run start at 0
BAND = math.radians(0.5)
ESTIMATE_OFFSET = 0.001


def theta_of(k, fell):
    t = k / RATE
    if fell:
        return 0.1 * math.exp(t)
    return 0.17 * math.exp(-t / 0.6) * math.cos(2 * math.pi * 0.7 * t) + 0.002 * math.sin(37 * t)


def stamp(message, k):
    message.header.stamp.sec = START + k // int(RATE)
    message.header.stamp.nanosec = (k % int(RATE)) * 10_000_000


def write_run(path, fell=False, samples=SAMPLES):
    """Write a synthetic closed-loop bag; every 10th sample has no estimate (nor effort)."""
    with BagWriter(path) as bag:
        for topic, msgtype in (('/vdi/truth', 'vdi_msgs/msg/PendulumState'),
                               ('/vdi/inclination', 'vdi_msgs/msg/Inclination'),
                               ('/vdi/effort', 'vdi_msgs/msg/EffortCommand'),
                               ('/vdi/controller/state', 'vdi_msgs/msg/ControllerState')):
            bag.add_topic(topic, msgtype)
        for k in range(samples):
            theta = theta_of(k, fell)
            truth = PendulumState(beta=theta + 0.01, theta=theta, phi=0.01, g_tilde=9.81,
                                  base_acceleration=0.1, effort=-800.0 * theta,
                                  fallen=fell and k == samples - 1)
            stamp(truth, k)
            bag.write('/vdi/truth', k, serialize_message(truth))
            if k % 10 == 0:
                continue
            estimate = Inclination(theta=theta + ESTIMATE_OFFSET, beta=theta + 0.01,
                                   g_tilde=9.8, phi=0.01)
            effort = EffortCommand(effort=-800.0 * estimate.theta)
            state = ControllerState(effort=effort.effort, status=(
                ControllerState.STATUS_FALLEN if fell and k == samples - 1 else 0))
            for topic, message in (('/vdi/inclination', estimate), ('/vdi/effort', effort),
                                   ('/vdi/controller/state', state)):
                stamp(message, k)
                bag.write(topic, k, serialize_message(message))


def independent_summary(fell):
    """Return (settle time, steady RMS, peak |effort|) computed here, sample by sample."""
    times = [k / RATE for k in range(SAMPLES)]
    thetas = [theta_of(k, fell) for k in range(SAMPLES)]
    efforts = [-800.0 * (theta_of(k, fell) + ESTIMATE_OFFSET)
               for k in range(SAMPLES) if k % 10]
    first_inside = SAMPLES
    while first_inside > 0 and abs(thetas[first_inside - 1]) <= BAND:
        first_inside -= 1
    if fell or first_inside == SAMPLES:
        return math.inf, math.nan, max(abs(e) for e in efforts)
    steady = thetas[first_inside:]
    rms = math.sqrt(sum(x * x for x in steady) / len(steady))
    return times[first_inside], rms, max(abs(e) for e in efforts)


@pytest.fixture
def bags(tmp_path):
    write_run(tmp_path / 'settles')
    write_run(tmp_path / 'falls', fell=True)
    return tmp_path / 'settles', tmp_path / 'falls'


def test_summary_equals_an_independent_computation(bags):
    settles = run_summary(load_run(bags[0]))
    settle_time, rms, peak = independent_summary(fell=False)
    assert 1.0 < settle_time < 5.0        # the synthetic run does settle, after a while
    assert settles.settle_time == pytest.approx(settle_time, abs=1e-9)
    assert settles.steady_rms == pytest.approx(rms, rel=1e-12)
    assert settles.peak_effort == pytest.approx(peak, rel=1e-12)
    assert not settles.fell and settles.angle_source == 'truth'
    assert settles.duration == pytest.approx((SAMPLES - 1) / RATE)
    falls = run_summary(load_run(bags[1]))
    assert falls.fell and math.isinf(falls.settle_time) and math.isnan(falls.steady_rms)
    assert falls.peak_effort == pytest.approx(independent_summary(fell=True)[2], rel=1e-12)


def test_run_series_and_error_matched_by_stamp(bags):
    run = load_run(bags[0])
    assert run['truth']['topic'] == '/vdi/truth' and run.effort_unit == 'N m'
    assert run['truth']['t'][0] == 0.0 and run['truth']['t'][-1] == pytest.approx(9.99)
    t, error = run.error('theta')
    assert len(t) == SAMPLES - SAMPLES // 10
    assert error == pytest.approx([ESTIMATE_OFFSET] * len(t), abs=1e-12)
    assert run.error('g_tilde')[1] == pytest.approx([-0.01] * len(t), abs=1e-12)


def test_plot_writes_figures_and_prints_summaries(bags, tmp_path, capsys):
    out = tmp_path / 'figures'
    assert main([str(bags[0]), str(bags[1]), '-o', str(out)]) == 0
    printed = capsys.readouterr().out
    names = [f'{run}_{kind}.png' for run in ('settles', 'falls', 'overlay')
             for kind in ('angles', 'effort', 'base', 'error')]
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    for name in names:
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    settle_time, rms, peak = independent_summary(fell=False)
    assert (f'settles: settled into +-0.5 deg at {settle_time:.2f} s, steady theta RMS '
            f'{math.degrees(rms):.3f} deg (truth), peak |effort| {peak:.1f} N m, fell: no') \
        in printed
    assert 'falls: not settled into +-0.5 deg, steady theta RMS n/a (truth)' in printed
    assert 'fell: yes' in printed


def test_estimate_only_bag(tmp_path, capsys):
    path = tmp_path / 'robot'
    with BagWriter(path) as bag:
        bag.add_topic('/robot1/inclination', 'vdi_msgs/msg/Inclination')
        for k in range(50):
            message = Inclination(theta=0.0)
            stamp(message, k)
            bag.write('/robot1/inclination', k, serialize_message(message))
    assert main([str(path), '-o', str(tmp_path / 'out')]) == 0
    assert sorted(p.name for p in (tmp_path / 'out').iterdir()) == \
        ['robot_angles.png', 'robot_base.png']
    assert 'robot: settled into +-0.5 deg at 0.00 s' in capsys.readouterr().out


def test_bag_without_vdi_topics_fails_clearly(tmp_path, capsys):
    path = tmp_path / 'other'
    with BagWriter(path) as bag:
        bag.add_topic('/chatter', 'std_msgs/msg/String')
    assert main([str(path)]) == 1
    assert 'no vdi_msgs topics' in capsys.readouterr().err


@pytest.mark.parametrize('angle,fell,settle,rms', [
    ([0.0, 0.0, 0.0], False, 0.0, 0.0),             # never outside: settled from the start
    ([0.1, 0.0, 0.1], False, math.inf, math.nan),   # ends outside
    ([0.1, 0.0, 0.0], True, math.inf, math.nan),    # fell
    ([0.1, 0.003, 0.004], False, 1.0, math.sqrt((0.003 ** 2 + 0.004 ** 2) / 2)),
])
def test_summarize_edge_cases(angle, fell, settle, rms):
    summary = summarize('run', [0.0, 1.0, 2.0], angle, [1.0, -3.0], fell)
    assert summary.settle_time == settle
    assert summary.steady_rms == pytest.approx(rms, nan_ok=True)
    assert summary.peak_effort == 3.0


def test_summarize_with_a_steady_window():
    summary = summarize('run', [0.0, 1.0, 2.0, 3.0], [0.1, 0.0, 0.003, 0.004], [], False,
                        steady_after=2.5)
    assert summary.steady_rms == pytest.approx(0.004)
    assert math.isnan(summary.peak_effort)
