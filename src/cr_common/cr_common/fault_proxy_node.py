r"""fault_proxy: relays topics of the graph with message faults (:mod:`cr_common.faults`).

For each topic ``T`` of ``topics`` (its type in ``types``, its faults in ``faults``, one
``key=value,...`` text each, as :func:`cr_common.faults.parse_spec` reads), the node subscribes
to ``T`` and republishes each message, serialized as it came (no decoding), on ``T/faulty``:
dropped, delayed or duplicated as the topic's faults draw (seeded by ``seed``). Topics in
``latched`` keep the graph's latched QoS (reliable, transient local, depth 1); the others
the per-step QoS (reliable, volatile, ``STEP_QUEUE``). Delays run on wall time
(:meth:`cr_common.node.GraphNode.create_oneshot`). Counters per
topic (``<topic>_relayed``, ``_dropped``, ``_duplicated``) go to ``/diagnostics``.

    ros2 run cr_common fault_proxy --ros-args -p topics:="['/cr1/cmd_vel']" \
        -p types:="['geometry_msgs/msg/TwistStamped']" -p faults:="['drop=0.1']"
"""
from __future__ import annotations

import functools
import importlib
import sys

from cr_common.faults import FAULTY_SUFFIX, parse_spec
from cr_common.node import GraphNode, int_param, LATCHED, ParameterError, run, STEP_QUEUE
from rclpy.parameter import Parameter


class FaultProxyNode(GraphNode):
    """One relay per topic, each with its faults (module doc)."""

    def __init__(self, **kwargs):
        super().__init__('fault_proxy', **kwargs)
        self.seed = int_param(self, 'seed', 0, 0, 2**62, 'seed of the fault draws')
        lists = {}
        for name, text in (('topics', 'topics to relay to <topic>' + FAULTY_SUFFIX),
                           ('types', 'the type of each topic, e.g. std_msgs/msg/String'),
                           ('faults', "each topic's faults, e.g. 'drop=0.05,delay=0.01'"),
                           ('latched', 'topics of the latched QoS')):
            self.declare_parameter(name, Parameter.Type.STRING_ARRAY,
                                   _descriptor(text))
            value = self.get_parameter_or(name, None)
            lists[name] = [v for v in (value.value if value is not None else None) or [] if v]
        topics, types, specs = lists['topics'], lists['types'], lists['faults']
        if not (len(topics) == len(types) == len(specs)):
            raise ParameterError(f"parameters 'topics', 'types' and 'faults' must be of one "
                                 f'length, got {len(topics)}, {len(types)}, {len(specs)}')
        self.counters = {}
        self.keep = []
        for k, (topic, type_name, text) in enumerate(zip(topics, types, specs)):
            try:
                spec = parse_spec(text)
                msg_type = get_message(type_name)
            except (ValueError, AttributeError, ImportError) as err:
                raise ParameterError(f"parameter 'faults' or 'types' of {topic}: {err}") from None
            qos = LATCHED if topic in lists['latched'] else STEP_QUEUE
            pub = self.create_publisher(msg_type, topic + FAULTY_SUFFIX, qos)
            name = topic.strip('/').replace('/', '_')
            self.counters.update({f'{name}_relayed': 0, f'{name}_dropped': 0,
                                  f'{name}_duplicated': 0})
            relay = Relay(self, k, name, spec, pub)
            self.keep.append(relay)
            self.create_subscription(msg_type, topic, relay.on_message, qos, raw=True)
        self.get_logger().info(f'{len(topics)} topics relayed with faults')

    def later(self, delay: float, publisher, data: bytes) -> None:
        """Publish ``data`` on ``publisher`` ``delay`` s of wall time from now."""
        self.create_oneshot(delay, functools.partial(publisher.publish, data), clock=self.wall)


class Relay:
    """One topic: message n meets the fate FaultSpec.deliveries draws for it."""

    def __init__(self, node: FaultProxyNode, index: int, name: str, spec, publisher):
        self.node, self.index, self.name, self.spec, self.pub = node, index, name, spec, publisher
        self.n = 0

    def on_message(self, data: bytes) -> None:
        node = self.node
        delays = self.spec.deliveries(node.seed, self.index, self.n)
        self.n += 1
        if not delays:
            node.counters[f'{self.name}_dropped'] += 1
            return
        if len(delays) > 1:
            node.counters[f'{self.name}_duplicated'] += 1
        for delay in delays:
            node.counters[f'{self.name}_relayed'] += 1
            if delay > 0.0:
                node.later(delay, self.pub, data)
            else:
                self.pub.publish(data)


def get_message(type_name: str):
    """The Python class of ``pkg/msg/Type``."""
    pkg, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _descriptor(text):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(description=text)


def main(args=None):
    return run(FaultProxyNode, args)


if __name__ == '__main__':
    sys.exit(main())
