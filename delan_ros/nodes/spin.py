"""The Jazzy ``main()`` pattern shared by every node: init, spin, clean shutdown on SIGINT / SIGTERM,
one error line when a node cannot start."""

from __future__ import annotations

import signal
import sys
import threading
from typing import Any, Callable

import rclpy
import rclpy.logging
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.node import Node


def declare_parameters(node: Node, defaults: dict[str, Any], *,
                       loose_floats_only: bool = False,
                       descriptions: dict[str, str] | None = None) -> dict[str, Any]:
    """Declare every parameter of ``defaults`` on ``node`` and return their values.

    Types are loose (``-p frequency:=500`` sets a float parameter too; the node validates values),
    or, with ``loose_floats_only``, only the float parameters are. ``descriptions``: the text
    ``ros2 param describe`` shows (e.g. the parameter's range).
    """
    descriptions = descriptions or {}

    def descriptor(name: str, value: Any) -> ParameterDescriptor:
        return ParameterDescriptor(dynamic_typing=not loose_floats_only or isinstance(value, float),
                                   description=descriptions.get(name, ""))

    return {name: node.declare_parameter(name, value, descriptor(name, value)).value
            for name, value in defaults.items()}


def events_executor() -> Any:
    """rclpy's C++ EventsExecutor when this rclpy has it (Jazzy backport), else None.

    It dispatches callbacks without rebuilding a wait set per callback: at 500 Hz x 3 input topics
    it keeps up where the Python SingleThreadedExecutor falls behind (docs/estimation.md)."""
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
        return None
    return EventsExecutor()


class StartError(Exception):
    """A node cannot start with its parameters: ``spin_node`` logs the message as one error line
    and exits with status 1 (no traceback)."""


def spin_node(factory: Callable[[], Node], args: list[str] | None = None,
              executor: Callable[[], Any] | None = None) -> int:
    """Build a node with ``factory`` after ``rclpy.init`` and spin it until SIGINT / SIGTERM /
    shutdown; 0 on a clean stop, 1 when the node refused to start (:class:`StartError`).

    SIGINT and SIGTERM only set a flag that the spin loop reads between callbacks: no
    KeyboardInterrupt is raised inside a callback (a backlog of messages stops cleanly), and the
    context stays valid until the node was closed (``close()``: background threads that publish)
    and destroyed. ``executor``: optional factory of the executor (None or returning None: rclpy's
    SingleThreadedExecutor)."""
    rclpy.init(args=sys.argv if args is None else args,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set())
                for sig in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = factory()
        chosen = (executor() if executor is not None else None) or SingleThreadedExecutor()
        chosen.add_node(node)
        while rclpy.ok() and not stop.is_set():
            chosen.spin_once(timeout_sec=0.1)
        _restore(previous)  # a second Ctrl-C interrupts a close that hangs
    except StartError as error:
        rclpy.logging.get_logger(_node_name(factory)).error(str(error))
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            if rclpy.ok():
                node.get_logger().info("shutting down")
            node.destroy_node()
        rclpy.try_shutdown()
        _restore(previous)
    return 0


def _restore(handlers: dict[int, Any]) -> None:
    for sig, handler in handlers.items():
        signal.signal(sig, handler)


def _node_name(factory: Callable[[], Node]) -> str:
    """The logger name for a node that failed to start (its class's ROS name, e.g. estimator)."""
    return str(getattr(factory, "ROS_NAME", getattr(factory, "__name__", "node")))
