"""Message faults between the nodes of the graph: drop, delay, duplicate, per topic. ROS-free.

In the manner of ros2_fault_injection's proxies: a *fault proxy* (``cr_common.fault_proxy_node``)
subscribes to a topic ``T`` as its publishers write it and republishes each message on
``T`` + :data:`FAULTY_SUFFIX`, where the graph's subscribers of ``T`` read it (they are
remapped; ``cr_bringup.graph.graph_nodes``). Observers outside the graph (the recorder, the
launcher) still read ``T``: the bag holds what was sent.

A topic's faults are a :class:`FaultSpec`: each message is dropped with probability ``drop``;
a message that passes is delivered after ``delay`` s plus a uniform draw in ``[0, jitter]``
(so jittered messages may overtake each other), and with probability ``duplicate`` a second
copy follows with its own delay. The draws are counter-based (``cr_common.seeding``, purpose
:data:`FAULTS`): message ``n`` of topic ``k`` meets the same fate in every run of a seed.

Specifications are text, as on the launcher's command line (``--fault``)::

    drop=0.05                                   every faultable topic
    /cr1/cmd_vel:drop=0.2,delay=0.01         one topic (overrides the all-topics one)
    drop=0.05,duplicate=0.02,delay=0.005,jitter=0.02
"""
from __future__ import annotations

from dataclasses import dataclass, fields
import math
from typing import Iterable, Mapping, Sequence

from cr_common.seeding import FAULTS, uniform, WORLD

#: What the fault proxy appends to a topic's name for the graph's subscribers to read.
FAULTY_SUFFIX = '/faulty'
#: Draws per message: drop, first delay, duplicate, second delay.
_DRAWS = 4


@dataclass(frozen=True)
class FaultSpec:
    """The faults of one topic (module doc). All zero: the message passes at once."""

    drop: float = 0.0        #: probability that a message is lost
    delay: float = 0.0       #: s added to every delivered copy
    jitter: float = 0.0      #: s, the upper bound of a uniform extra delay per copy
    duplicate: float = 0.0   #: probability that a second copy is delivered

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f'fault {f.name!r} must be a number, got {v!r}')
            if f.name in ('drop', 'duplicate') and not 0.0 <= v <= 1.0:
                raise ValueError(f'fault {f.name!r} is a probability in [0, 1], got {v}')
            if f.name in ('delay', 'jitter') and not 0.0 <= v <= 60.0:
                raise ValueError(f'fault {f.name!r} is in [0, 60] s, got {v}')
            object.__setattr__(self, f.name, float(v))

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in fields(self))

    def text(self) -> str:
        """The specification as text, which :func:`parse_spec` reads back."""
        return ','.join(f'{f.name}={getattr(self, f.name):g}' for f in fields(self)
                        if getattr(self, f.name))

    def deliveries(self, seed: int, topic_index: int, n: int) -> list[float]:
        """The delays (s) of the copies of message ``n`` of topic ``topic_index`` that are
        delivered: [] when it is dropped, one delay, or two when it is duplicated.
        """
        def u(d):
            return uniform(seed, 0, WORLD, FAULTS, n, topic_index * _DRAWS + d)
        if self.drop and u(0) < self.drop:
            return []
        out = [self.delay + self.jitter * u(1)]
        if self.duplicate and u(2) < self.duplicate:
            out.append(self.delay + self.jitter * u(3))
        return out


def parse_spec(text: str) -> FaultSpec:
    """``key=value[,key=value...]`` (keys of :class:`FaultSpec`) -> FaultSpec; ValueError."""
    names = {f.name for f in fields(FaultSpec)}
    values = {}
    for part in (p.strip() for p in text.split(',')):
        if not part:
            continue
        key, eq, value = part.partition('=')
        key = key.strip()
        if not eq or key not in names:
            raise ValueError(f'fault {part!r}: expected key=value with key one of '
                             f'{sorted(names)}')
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f'fault {part!r}: {value!r} is not a number') from None
    return FaultSpec(**values)


def parse_faults(items: Iterable[str], topics: Sequence[str]) -> dict[str, FaultSpec]:
    """The faults of each of ``topics`` from ``[TOPIC:]SPEC`` items (module doc): an item
    without a topic applies to every topic, one with a topic to that topic only (later items
    win). Only active faults are returned; ValueError on an unknown topic or a bad spec.
    """
    every: FaultSpec | None = None
    per_topic: dict[str, FaultSpec] = {}
    for item in items:
        head, colon, tail = item.partition(':')
        if colon and head.startswith('/'):
            if head not in topics:
                raise ValueError(f'fault {item!r}: {head} is not a faultable topic; those are '
                                 + ', '.join(topics))
            per_topic[head] = parse_spec(tail)
        else:
            every = parse_spec(item)
    out = {t: per_topic.get(t, every) for t in topics}
    return {t: s for t, s in out.items() if s is not None and s.active}


def faults_text(faults: Mapping[str, FaultSpec]) -> list[str]:
    """``TOPIC:SPEC`` items that :func:`parse_faults` reads back to ``faults``."""
    return [f'{t}:{s.text()}' for t, s in faults.items()]
