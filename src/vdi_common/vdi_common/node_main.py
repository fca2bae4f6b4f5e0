"""The main() of every vdi node: start, spin, stop cleanly on Ctrl-C or SIGTERM."""

import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from vdi_common.qos import drop_rclpy_event_handlers
from vdi_common.schema import ParameterError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def run_nodes(node_classes, args=None):
    """
    Create each of node_classes, spin them on one executor until shutdown; return the exit code.

    Every node class takes its rclpy Node options as keyword arguments (`**node_options`), so a
    process can host one node or several (the composed layout) the same way.

    Ctrl-C and SIGTERM stop the spin between two callbacks, and only then is anything destroyed.
    rclpy's own handler shuts the context down from its signal thread while the executor may be
    taking a message: that failed ('Unable to convert call argument') or crashed (SIGSEGV, about
    one stop in a hundred while flooded with messages). So the executor spins in a thread of its
    own, and the signal, caught here in the main thread, wakes it with a guard condition.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    nodes = []
    executor = SingleThreadedExecutor()
    stopping = threading.Event()
    stopped = threading.Event()
    failures = []

    def spin():
        try:
            while not stopping.is_set():
                executor.spin_once()
        except ExternalShutdownException:
            pass
        except BaseException as error:   # re-raised in the main thread, after the clean-up
            failures.append(error)
        finally:
            stopped.set()

    try:
        for node_class in node_classes:
            nodes.append(node_class())
            drop_rclpy_event_handlers(nodes[-1])
            executor.add_node(nodes[-1])
        wake = nodes[0].create_guard_condition(lambda: None)

        def stop(signum, frame):
            if not stopping.is_set():   # a second Ctrl-C may come while the nodes are destroyed
                stopping.set()
                wake.trigger()
        for number in STOP_SIGNALS:
            signal.signal(number, stop)
        spinner = threading.Thread(target=spin, name='executor')
        spinner.start()
        stopped.wait()
        spinner.join()
        if failures:
            raise failures[0]
    except ParameterError as error:
        # A bad parameter is the user's to fix: say which and why, without a traceback.
        print(f'[FATAL] {error}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        pass   # Ctrl-C while the nodes were being made
    finally:
        stopping.set()
        executor.shutdown()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_node(node_class, args=None):
    """Create node_class(), spin it until shutdown; return the process exit code."""
    return run_nodes([node_class], args)
