"""
Several nodes in one process on one executor: the rclpy form of a component container.

usage: container SPEC.json

SPEC is what `bringup --composed` writes: a list of {"package", "executable", "name",
"arguments"} with each node's ROS arguments (name, namespace, remappings, parameter files),
exactly those its own process would get. A node class is found by the `vdi_components` entry
point of its package named like its executable (`sim_node = vdi_sim.sim_node:SimNode` in
setup.py): the class takes rclpy Node options as keyword arguments, and each node gets its
arguments as `cli_args` without the process's global arguments, so every node keeps its own
name, namespace, remappings and parameters. One SingleThreadedExecutor spins them all; the exit
codes are those of a node's own process (vdi_common.node_main).
"""

from functools import partial
from importlib.metadata import entry_points
import json
import sys

from vdi_common.node_main import run_nodes

GROUP = 'vdi_components'


def write_spec(path, nodes):
    """
    Write the SPEC of nodes to path: (package, executable, name, command) each.

    command is the node's own command line (program, then its ROS arguments from --ros-args
    on): the container gives each node those arguments, so it runs as in its own process.
    """
    path.write_text(json.dumps([
        {'package': package, 'executable': executable, 'name': name, 'arguments': command[1:]}
        for package, executable, name, command in nodes], indent=2))


class ComponentError(LookupError):
    """A node that cannot run composed (its package registers no component for it)."""


def component_class(package, executable):
    """Return the node class registered for package's executable; ComponentError if none."""
    for point in entry_points(group=GROUP, name=executable):
        if point.dist is None or point.dist.name.replace('-', '_') == package:
            return point.load()
    raise ComponentError(f"package '{package}' registers no '{executable}' in the "
                         f"'{GROUP}' entry points: it cannot run composed")


def main(argv=None):
    """Start every node of the spec in this process; return the exit code."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or args[0] in ('-h', '--help'):
        print(__doc__.strip())
        return 0 if args and args[0] in ('-h', '--help') else 2
    with open(args[0]) as stream:
        spec = json.load(stream)
    try:
        factories = [partial(component_class(node['package'], node['executable']),
                             cli_args=node['arguments'], use_global_arguments=False)
                     for node in spec]
    except ComponentError as error:
        print(f'[FATAL] {error}', file=sys.stderr)
        return 2
    return run_nodes(factories)


if __name__ == '__main__':
    sys.exit(main())
