"""colony_ir_link: one colony robot's side of a mating's genome exchange over IR.

The robot's IR link, apart from its learner (``colony_agent``), as on the robot: it carries
the genome of the agent living in the robot, and when the colony's simulator has found a
mating of the robot it exchanges genomes with the partner over the colony's authenticated
handshake (cr_colony.genes_ir: the initiator sends the REQUEST). Relative names, for one
robot namespace::

    colony/event     cr_interfaces/ColonyEvent     born (the genome to carry), mated (the
                                                   initiator marked), in sequence
    ir/tx, ir/rx     cr_interfaces/IrFrame         a mating's handshake, carrying the genome
    colony/genome    cr_interfaces/ColonyGenome    -> the partner's genome received over IR

Frames that come while no mating of this robot is open wait for its next one (at most
``FRAMES_KEPT``; more are dropped and counted): the MATED event comes after every event
before it, so a robot always answers with the genome of the agent living in it then. Refused
frames (forged, replayed, misaddressed) count as ``rejected_frame_<reason>``, refused genomes
as ``rejected_genome_ir_<reason>``, a genome from another robot than the mated one as
``rejected_frame_partner``. Events are applied in their sequence, each once
(cr_colony.inbox.Inbox); a newborn's genome out of its ranges (``genome``) and an event of
another agent than the one living here (``wrong_agent``) are refused and counted, and do not
use up their sequence number. At the end (shutdown) the counters go to ``state_file`` (npz).

    ros2 run cr_colony colony_ir_link --ros-args -r __ns:=/cr1 -p auth_key:="'<hex>'"
"""
from __future__ import annotations

import json
import os
import time

from cr_common.node import EVENT_HISTORY, GraphNode, param, ParameterError, run, stamp_ns, \
    STEP_QUEUE
from cr_common.robots import STEP_NS
from cr_interfaces.msg import ColonyEvent, ColonyGenome, IrFrame
from cr_ir_link.ir_link_node import frame_from_msg, frame_to_msg
from cr_ir_link.protocol import parse_key
import numpy as np
from std_msgs.msg import Header

from .genes_ir import GenomeLink
from .inbox import Inbox, newborn_genes
from .params import colony_configuration, robot_param

#: Frames kept while no mating of this robot is open (module doc).
FRAMES_KEPT = 32


class ColonyIrLinkNode(GraphNode):

    def __init__(self, **kwargs):
        super().__init__('colony_ir_link', **kwargs)
        config, _, _ = colony_configuration(self)
        n_robots = int(config['colony.robots'])
        self.robot = robot_param(self, n_robots)
        self.state_file = param(self, 'state_file', '',
                                "npz the link's counters are written to at the end ('' = none)")
        try:
            key = parse_key(param(self, 'auth_key', '', "the colony's IR key, hex ('' = none)"))
        except ValueError as err:
            raise ParameterError(str(err)) from None
        self.link = GenomeLink(self.robot, n_robots, key, epoch=time.time_ns())
        self.agent = -1                                 # the agent living in the robot
        self.mating: tuple[int, int] | None = None     # (step stamp, partner) while open
        self.held: list = []                            # frames waiting for a mating
        self.reported: ColonyGenome | None = None
        self.now_ns = 0
        self.inbox = Inbox(self.apply)
        self.counters.update(events=0, matings=0, events_repeated=0, genomes_received=0,
                             frames_dropped=0)
        self.tx_pub = self.create_publisher(IrFrame, 'ir/tx', STEP_QUEUE)
        self.genome_pub = self.create_publisher(ColonyGenome, 'colony/genome', STEP_QUEUE)
        self.create_subscription(ColonyEvent, 'colony/event', self.on_event, EVENT_HISTORY)
        self.create_subscription(IrFrame, 'ir/rx', self.on_frame, STEP_QUEUE)

    def on_event(self, msg: ColonyEvent) -> None:
        self.inbox.put(int(msg.sequence), msg)
        self.counters['events_repeated'] = self.inbox.repeated

    def apply(self, msg: ColonyEvent) -> bool:
        """Carry a newborn's genome or open a mating; False: refused (module doc)."""
        if msg.kind == ColonyEvent.BORN:
            genes = newborn_genes(msg, self.reject)
            if genes is None:
                return False
            self.agent = int(msg.agent)
            self.link.carry(genes)
        elif self.agent != msg.agent:
            self.reject('wrong_agent', f'event {msg.kind} of agent {msg.agent} (this robot '
                                       f'carries {self.agent})')
            return False
        elif msg.kind == ColonyEvent.MATED:
            self.counters['matings'] += 1
            self.mating = (stamp_ns(msg.header.stamp), int(msg.other))
            self.now_ns = max(self.now_ns, self.mating[0])
            if msg.initiator:
                self.transmit(self.link.initiate(self.mating[0]))
            held, self.held = self.held, []
            for frame in held:
                self.on_frame(frame)
        elif msg.kind != ColonyEvent.CAPTURED:
            self.reject('event', f'kind {msg.kind}')
            return False
        self.counters['events'] += 1
        return True

    def on_frame(self, msg: IrFrame) -> None:
        """A frame the channel delivered (module doc): it waits for this robot's mating."""
        if self.mating is None:
            if self.reported is not None and stamp_ns(msg.header.stamp) == \
                    stamp_ns(self.reported.header.stamp):
                self.genome_pub.publish(self.reported)     # the simulator asks again
            if len(self.held) < FRAMES_KEPT:
                self.held.append(msg)
            else:
                self.counters['frames_dropped'] += 1
            return
        replies, received = self.link.on_frame(frame_from_msg(msg), self.now_ns)
        self.count_link()
        self.transmit(replies)
        if received is None:
            return
        self.counters['genomes_received'] += 1
        stamp, partner = self.mating
        self.mating = None
        self.reported = ColonyGenome(
            header=Header(stamp=msg.header.stamp), step=stamp // STEP_NS,
            agent=max(self.agent, 0), partner=received.partner,
            accepted=not received.reason, reason=received.reason,
            genome=[] if received.genes is None else [float(g) for g in received.genes])
        if received.partner != partner:
            self.reject('frame_partner', f'genome from robot {received.partner}, mated with '
                                         f'{partner}')
        self.genome_pub.publish(self.reported)

    def transmit(self, frames) -> None:
        for frame in frames:
            self.tx_pub.publish(frame_to_msg(frame))

    def count_link(self) -> None:
        for key, value in self.link.counters().items():
            name = key.replace('frames_rejected_', 'rejected_frame_').replace(
                'genome_', 'rejected_genome_ir_')
            self.counters[name] = value

    def on_shutdown(self) -> None:
        if self.state_file:
            os.makedirs(os.path.dirname(os.path.abspath(self.state_file)), exist_ok=True)
            np.savez(self.state_file, counters=json.dumps(self.counters))
        super().on_shutdown()


def main(args=None):
    return run(ColonyIrLinkNode, args)
