"""What every node of the graph shares: parameter descriptors, diagnostics, a main loop.

It sits in cr_vision only because that is the lowest package every node package depends on;
it holds no vision logic.

* ``STEP_QUEUE`` and ``LATCHED``: the two kinds of QoS the graph uses;
* :func:`float_param`, :func:`int_param` declare a parameter with a descriptor and a range;
* :func:`diagnostics` turns a dict of counters into a ``/diagnostics`` message;
* :func:`run` is the whole ``main()`` of a node: init, construct, spin until SIGINT, SIGTERM
  or the node sets ``done``; call the node's ``on_shutdown()`` (flush what it holds) and exit
  with the node's ``exit_code`` (default 0). An invalid parameter stops the node at start
  with one line naming it, and exit code 2.
"""
from __future__ import annotations

import signal
import sys
from typing import Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header


#: Depth of the per-step topics of the graph (reliable, volatile): images, states, decisions,
#: wheel commands, IR frames.
STEP_QUEUE = 10
#: A topic whose last message a late joiner must still get.
LATCHED = QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                     durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


class ParameterError(ValueError):
    """A parameter value a node refuses (the message names the parameter)."""


def float_param(node: Node, name: str, default: float, lo: float, hi: float,
                description: str) -> float:
    """Declare a float parameter in [lo, hi] and return its value."""
    node.declare_parameter(name, float(default), ParameterDescriptor(
        description=description,
        floating_point_range=[FloatingPointRange(from_value=float(lo), to_value=float(hi))]))
    return float(node.get_parameter(name).value)


def int_param(node: Node, name: str, default: int, lo: int, hi: int, description: str) -> int:
    """Declare an integer parameter in [lo, hi] and return its value."""
    node.declare_parameter(name, int(default), ParameterDescriptor(
        description=description, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=1)]))
    return int(node.get_parameter(name).value)


def param(node: Node, name: str, default, description: str, choices=None):
    """Declare a parameter of ``default``'s type; a str may be limited to ``choices``."""
    node.declare_parameter(name, default, ParameterDescriptor(
        description=description + (f' (one of {", ".join(choices)})' if choices else '')))
    value = node.get_parameter(name).value
    if choices is not None and value not in choices:
        raise ParameterError(f'parameter {name!r} must be one of {list(choices)}, got {value!r}')
    return value


def diagnostics(node: Node, counters: dict, rejected_prefix: str = 'rejected') -> DiagnosticArray:
    """A DiagnosticArray with one status named after the node, one value per counter."""
    rejected = sum(v for k, v in counters.items() if k.startswith(rejected_prefix))
    return DiagnosticArray(
        header=Header(stamp=node.get_clock().now().to_msg()),
        status=[DiagnosticStatus(
            level=DiagnosticStatus.WARN if rejected else DiagnosticStatus.OK,
            name=node.get_fully_qualified_name(), message=f'{rejected} inputs rejected',
            values=[KeyValue(key=k, value=str(v)) for k, v in counters.items()])])


def run(make_node: Callable[[], Node], args=None) -> int:
    """Run one node until shutdown; see the module doc. Returns the exit code.

    SIGINT and SIGTERM end the loop (within 0.1 s) while the ROS context is still valid, so
    ``on_shutdown`` may still publish; a second signal ends the process at once.
    """
    stop = []

    def on_signal(signum, frame):
        if stop:
            raise KeyboardInterrupt
        stop.append(signum)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not stop and not getattr(node, 'done', False):
            executor.spin_once(timeout_sec=0.1)
        code = getattr(node, 'exit_code', 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterError, ParameterException, InvalidParameterValueException,
            InvalidParameterTypeException) as err:
        print(f'[FATAL] invalid parameter: {err}', file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            on_shutdown = getattr(node, 'on_shutdown', None)
            if on_shutdown is not None:
                on_shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code
