"""The main() of every vdi node: start, spin, stop cleanly on Ctrl-C or SIGTERM."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from vdi_common.schema import ParameterError


def run_nodes(node_classes, args=None):
    """
    Create each of node_classes, spin them on one executor until shutdown; return the exit code.

    Every node class takes its rclpy Node options as keyword arguments (`**node_options`), so a
    process can host one node or several (the composed layout) the same way.
    """
    rclpy.init(args=args)
    nodes = []
    executor = SingleThreadedExecutor()
    try:
        for node_class in node_classes:
            nodes.append(node_class())
            executor.add_node(nodes[-1])
        executor.spin()
    except ParameterError as error:
        # A bad parameter is the user's to fix: say which and why, without a traceback.
        print(f'[FATAL] {error}', file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # Ctrl-C shuts the context down under the executor; a message it was taking then fails
        # ('Unable to convert call argument'). That is the shutdown, not a fault of the node.
        if rclpy.ok():
            raise
    finally:
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_node(node_class, args=None):
    """Create node_class(), spin it until shutdown; return the process exit code."""
    return run_nodes([node_class], args)
