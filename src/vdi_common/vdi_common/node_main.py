"""The main() of every vdi node: start, spin, stop cleanly on Ctrl-C or SIGTERM."""

import sys

import rclpy
from rclpy.executors import ExternalShutdownException

from vdi_common.parameters import ParameterError


def run_node(node_class, args=None):
    """Create node_class(), spin it until shutdown; return the process exit code."""
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        rclpy.spin(node)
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
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
