"""System files: parsing, checks with clear messages, command lines, the demo systems."""

from pathlib import Path

from ament_index_python.packages import get_package_prefix
import pytest
from vdi_bringup.system import (find_program, load_system, node_command, overrides_document,
                                parse_system, SystemFileError)
import yaml

CONFIG = Path(__file__).resolve().parents[3] / 'config'


def write(tmp_path, text, name='system.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.fixture
def params_file(tmp_path):
    (tmp_path / 'params').mkdir()
    return write(tmp_path, '/**:\n  ros__parameters: {a: 1}\n', 'params/p.yaml')


def test_full_node_entry(tmp_path, params_file):
    system = load_system(write(tmp_path, """
system: {startup_timeout: 12.5, wait_for_graph: false, env: {A: x}}
nodes:
  - name: sim
    package: vdi_sim
    executable: sim_node
    namespace: robot1
    parameters: [params/p.yaml, {lockstep: true, mode: 'true'}, {rate_hz: 50.0}]
    remappings: {effort: /other/effort}
    arguments: [--verbose]
    ros_arguments: [--log-level, debug]
    env: {B: 2}
    respawn: true
    respawn_delay: 0.5
    respawn_max: 2
    required: true
"""))
    assert system.startup_timeout == 12.5
    assert system.env == {'A': 'x'}
    (node,) = system.nodes
    assert node.namespace == '/robot1'
    assert node.parameter_files == (params_file,)
    assert node.parameter_overrides == {'lockstep': True, 'mode': 'true', 'rate_hz': 50.0}
    assert node.env == {'B': '2'}
    assert (node.respawn, node.respawn_delay, node.respawn_max, node.required) == \
        (True, 0.5, 2, True)
    assert node.wait_for_graph is False     # the system default
    assert node_command(node, '/x/sim_node', '/tmp/o.yaml') == [
        '/x/sim_node', '--verbose', '--ros-args', '-r', '__node:=sim', '-r', '__ns:=/robot1',
        '-r', 'effort:=/other/effort', '--params-file', str(params_file),
        '--params-file', '/tmp/o.yaml', '--log-level', 'debug']
    # Keyed /**/NAME and given last: it wins over the files' /** and /**/NAME sections.
    document = overrides_document(node)
    assert document == {'/**/sim': {'ros__parameters': {
        'lockstep': True, 'mode': 'true', 'rate_hz': 50.0}}}
    assert yaml.safe_load(yaml.safe_dump(document)) == document
    with pytest.raises(ValueError, match='give overrides_file'):
        node_command(node, '/x/sim_node')


def test_defaults_and_program_path(tmp_path):
    script = write(tmp_path, '', 'node.py')
    system = load_system(write(tmp_path, 'nodes: [{name: n, executable: node.py}]'))
    (node,) = system.nodes
    assert node.package is None and Path(node.executable) == script
    with pytest.raises(SystemFileError, match='node.py is not executable'):
        find_program(node)
    script.chmod(0o755)
    assert find_program(node) == script
    assert node.namespace is None and node.fully_qualified_name == 'n'
    assert (node.respawn, node.respawn_max, node.required, node.wait_for_graph) == \
        (False, 3, False, True)
    assert node_command(node, script) == [str(script), '--ros-args', '-r', '__node:=n']


@pytest.mark.parametrize('text,words', [
    ('nodes: []', ["'nodes' must be a non-empty list"]),
    ('nodes: [{name: a, executable: x.py}]', ['x.py does not exist']),
    ('nodes: [{name: a, package: p, executable: e, colour: red}]',
     ['nodes[0]', "('a')", 'unknown key colour']),
    ('nodes: [{package: p, executable: e}]', ["'name' is required"]),
    ('nodes: [{name: a, package: p}]', ["'executable' is required"]),
    ('nodes: [{name: a, package: p, executable: e}, {name: a, package: q, executable: e}]',
     ["two nodes are named 'a'"]),
    ('nodes: [{name: a, package: p, executable: e, parameters: [missing.yaml]}]',
     ['parameters[0]', 'missing.yaml does not exist']),
    ('nodes: [{name: a, package: p, executable: e, parameters: [3]}]',
     ['parameters[0] must be a file path or a mapping']),
    ('nodes: [{name: a, package: p, executable: e, respawn_max: 0}]', ["'respawn_max'"]),
    ('nodes: [{name: a, package: p, executable: e, respawn: yes please}]', ['respawn']),
    ('nodes: [{name: a, package: p, executable: e, respawn_delay: -1}]', ['respawn_delay']),
    ('system: {startup_timeout: 0}\nnodes: [{name: a, package: p, executable: e}]',
     ['startup_timeout', '> 0.0']),
    ('launch: []', ['unknown key launch']),
    ('nodes: [{name: a, package: p, executable: e}', ['not valid YAML']),
])
def test_bad_files_are_rejected_with_the_reason(tmp_path, text, words):
    path = write(tmp_path, text)
    with pytest.raises(SystemFileError) as error:
        load_system(path)
    message = str(error.value)
    assert str(path) in message
    for word in words:
        assert word in message


def test_missing_file():
    with pytest.raises(SystemFileError, match='cannot read'):
        load_system('/nonexistent/system.yaml')


def test_namespace_and_parameter_overrides(tmp_path):
    system = parse_system({'nodes': [
        {'name': 'a', 'package': 'p', 'executable': 'e', 'parameters': [{'x': 1}]},
        {'name': 'b', 'package': 'p', 'executable': 'e'}]}, tmp_path / 's.yaml')
    changed = system.with_namespace('robot2').with_parameters({'a': {'x': 2, 'y': 'z'}})
    assert [n.namespace for n in changed.nodes] == ['/robot2', '/robot2']
    assert changed.node('a').parameter_overrides == {'x': 2, 'y': 'z'}
    assert changed.node('b').parameter_overrides == {}
    assert system.node('a').parameter_overrides == {'x': 1}
    with pytest.raises(SystemFileError, match='no node named c'):
        system.with_parameters({'c': {'x': 1}})


def test_program_found_like_ros2_run(tmp_path):
    system = parse_system({'nodes': [
        {'name': 'vdi_sim', 'package': 'vdi_sim', 'executable': 'sim_node'},
        {'name': 'b', 'package': 'vdi_sim', 'executable': 'no_such_exe'},
        {'name': 'c', 'package': 'no_such_package', 'executable': 'e'}]}, tmp_path / 's.yaml')
    assert find_program(system.nodes[0]) == \
        Path(get_package_prefix('vdi_sim'), 'lib', 'vdi_sim', 'sim_node')
    with pytest.raises(SystemFileError, match="no executable 'no_such_exe' in package 'vdi_sim'"):
        find_program(system.nodes[1])
    with pytest.raises(SystemFileError, match="package 'no_such_package' not found"):
        find_program(system.nodes[2])


@pytest.mark.parametrize('name,mode', [('torque_demo.yaml', 'torque'),
                                       ('acceleration_demo.yaml', 'acceleration')])
def test_demo_systems(name, mode):
    system = load_system(CONFIG / name)
    paper = CONFIG / f'paper_{mode}.yaml'
    defaults = yaml.safe_load((CONFIG / 'vdi.yaml').read_text())
    nodes = {n.name: n for n in system.nodes}
    assert set(nodes) == {'vdi_sim', 'vdi_estimator', 'vdi_controller'}
    for node in system.nodes:
        assert node.package == node.name and node.namespace == '/vdi' and node.required
        assert node.parameter_files == (CONFIG / 'vdi.yaml', paper)
        find_program(node)
        # A misspelt override would be an undeclared parameter, silently ignored by the node.
        declared = set(defaults[f'/**/{node.name}']['ros__parameters'])
        assert set(node.parameter_overrides) - {'use_sim_time'} <= declared, node.name
    sim = nodes['vdi_sim'].parameter_overrides
    assert sim == {'lockstep': True, 'publish_clock': True, 'real_time_factor': 0.0}
    assert yaml.safe_load(paper.read_text())['/**/vdi_sim']['ros__parameters']['actuation'] == \
        mode
    # Lockstep: each set waits for the effort answering the previous one, as the sim does.
    assert nodes['vdi_estimator'].parameter_overrides == {
        'use_sim_time': True, 'effort_wait': 1.0}
    assert nodes['vdi_controller'].parameter_overrides == {'use_sim_time': True}
