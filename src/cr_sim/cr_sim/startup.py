"""The simulator's start-up: its parameters of the world, and what it waits for before the
first trial (every link of a control step up, the recorder subscribed and settled).
"""
import time

from cr_common.faults import FAULTY_SUFFIX
from cr_common.node import float_param, int_param, param, ParameterError
from cr_sim.config import Config, ENTRIES, load

#: s of wall time the graph must have stayed ready, with the recorder subscribed, before the
#: first trial: endpoint discovery is told to each participant on its own, and the simulator's
#: view of the recorder's subscriptions can be ahead of a publisher's (a vision node whose
#: first blobs went out before it had matched the recorder: a step missing in the bag).
RECORDER_SETTLE = 0.5
#: The sections of the configuration (cr_sim.config) the simulator is made of; each entry is
#: a parameter of the same name (``world.arena_size``, ``ir.half_angle``, ...).
WORLD_SECTIONS = ('world', 'camera', 'calibration', 'ir', 'placement', 'trial')


def world_configuration(node) -> Config:
    """Declare the simulator's entries of the configuration as parameters (their ranges and
    reasons from cr_sim.config) and validate them together.
    """
    values = {}
    for e in ENTRIES:
        if e.key.split('.')[0] not in WORLD_SECTIONS and e.key != 'control.receiver_phase':
            continue
        text = f'{e.reason} ({e.unit})' if e.unit else e.reason
        if e.choices:
            values[e.key] = param(node, e.key, e.default, text, e.choices)
        elif isinstance(e.default, bool):
            values[e.key] = param(node, e.key, e.default, text)
        elif isinstance(e.default, int):
            values[e.key] = int_param(node, e.key, e.default, e.low, e.high, text)
        else:
            values[e.key] = float_param(node, e.key, e.default, e.low, e.high, text)
    try:
        return load(data=values)
    except ValueError as err:
        raise ParameterError(str(err)) from None


class StartUp:
    """What SimulatorNode waits for before its first trial (a mixin of the node shell)."""

    def graph_ready(self) -> bool:
        if any(not self.recorder_subscribes(t) for t in self.recorded_topics):
            return False
        subscribers = self.subscribers
        for n in self.ns:
            # vision, wheels, ir_link and learner of each robot: every link of a control step
            if (subscribers(f'{n}/camera/image_raw') < 1 + self.recorded(f'{n}/camera/image_raw')
                    or self.count_publishers(f'{n}/cmd_vel') < 1
                    or self.count_publishers(f'{n}/learner/decision') < 1
                    or subscribers(f'{n}/learner/decision')
                    < 2 + self.recorded(f'{n}/learner/decision')    # wheels, ir_link
                    or self.count_publishers(f'{n}/ir/tx') < 1
                    or self.count_publishers(f'{n}/ir/status') < 1
                    or subscribers(f'{n}/ir/rx') < 1 + self.recorded(f'{n}/ir/rx')
                    or subscribers(f'{n}/mating_result') < 1):
                return False
        if (subscribers('/trial_event')
                < self.event_subscribers + self.recorded('/trial_event')):
            return False
        return all(b is not None for b in self.books)

    def graph_settled(self) -> bool:
        """Ready (graph_ready), and when recording, so for RECORDER_SETTLE without a break."""
        if not self.graph_ready():
            self.ready_since = None
            return False
        if not self.recorded_topics:
            return True
        now = time.monotonic()
        if self.ready_since is None:
            self.ready_since = now
        return now - self.ready_since >= RECORDER_SETTLE

    def subscribers(self, topic: str) -> int:
        """Subscribers of ``topic``: when a fault proxy relays it, those of its relayed topic
        (the proxy and any reader of the original, e.g. the recorder, count once).
        """
        n = self.count_subscribers(topic)
        if topic in self.faulty_topics:
            n += self.count_subscribers(topic + FAULTY_SUFFIX) - 1
        return n

    def recorded(self, topic: str) -> int:
        """1 if the recorder subscribes to ``topic`` (it then counts among its subscribers)."""
        return int(topic in self.recorded_topics)

    def recorder_subscribes(self, topic: str) -> bool:
        return any(f'{e.node_namespace.rstrip("/")}/{e.node_name}' == self.recorder
                   for e in self.get_subscriptions_info_by_topic(topic))
