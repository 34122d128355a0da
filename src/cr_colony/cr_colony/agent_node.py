"""colony_agent: one colony robot's agent (its forage and mate learners and its genome).

The agent is ``cr_evolution.agent.ColonyAgent``: the array engine's own code for one agent
(the behaviour its energy selects, the shaping reward, Sarsa(lambda) of each behaviour's
learner, eqs. 3-8), with the seed and colony of the run (``colony_configuration``), so that
it decides as the same agent does in the array engine. Relative names, for one robot
namespace::

    colony/view      cr_interfaces/ColonyView      what the robot sees and its energy
    colony/event     cr_interfaces/ColonyEvent     mated, captured, born, in sequence
    colony/decision  cr_interfaces/ColonyDecision  -> the answer to each view
    ir/tx, ir/rx     cr_interfaces/IrFrame         a mating's handshake, carrying the genome
    colony/genome    cr_interfaces/ColonyGenome    -> the partner's genome received over IR

Genes over IR (cr_colony.genes_ir): when a MATED event is applied, the robot exchanges
genomes with its partner over the colony's authenticated IR handshake (the initiator sends
the REQUEST), and reports what it received, or why it refused it, on ``colony/genome``. Frames
that come while no mating of this robot is open wait for its next one (at most
``FRAMES_KEPT``; more are dropped and counted): the MATED event comes after every event
before it, so a robot always answers with the genome of the agent living in it then.
Refused frames (forged, replayed, misaddressed) count as ``rejected_frame_<reason>``, refused
genomes as ``rejected_genome_ir_<reason>``.

Events are applied in their sequence, each once (cr_colony.inbox.Inbox: the simulator's
history handed again to a late joiner is not applied twice); a view waits until every event
sent before it is applied. A birth starts a new agent with the genome the event carries, in
the same node: zero weights, its genes as its learners' meta-parameters. A refused event
does not use up its sequence number: the simulator's event of that number is still
applied. A view of a step already answered (a retransmission) gets the same decision
again. Refused and counted
(``rejected_<why>``), changing nothing: a genome out of its ranges or malformed (``genome``,
cr_evolution.genome.check_genome), a view for another agent than the one living here
(``wrong_agent``), a view with an energy outside [0, 1] or a NaN where a value must be
(``view``). At the end (shutdown) the agent's learners and counters go to ``state_file``
(npz).

    ros2 run cr_colony colony_agent --ros-args -r __ns:=/cr1
"""
from __future__ import annotations

import json
import math
import os
import time

from cr_common.node import (EVENT_HISTORY, GraphNode, int_param, param, ParameterError, run,
                            stamp_ns, STEP_QUEUE)
from cr_common.robots import STEP_NS
from cr_evolution.agent import ColonyAgent
from cr_evolution.genome import check_genome
from cr_interfaces.msg import ColonyDecision, ColonyEvent, ColonyGenome, ColonyView, IrFrame
from cr_ir_link.ir_link_node import frame_from_msg, frame_to_msg
from cr_ir_link.protocol import parse_key
import numpy as np
from std_msgs.msg import Header

from .genes_ir import GenomeLink
from .inbox import Inbox
from .params import colony_configuration

#: Frames kept while no mating of this robot is open (module doc).
FRAMES_KEPT = 32


def view_values(msg: ColonyView) -> np.ndarray:
    """The 8 values of ``cr_sim.colony.look`` from a view (the eighth, which look leaves at 0
    and no agent reads, is not sent).
    """
    return np.array([msg.robot_seen, msg.feature, msg.angle, msg.size, msg.battery_seen,
                     msg.battery_angle, msg.battery_size, 0.0], dtype=float)


class ColonyAgentNode(GraphNode):

    def __init__(self, **kwargs):
        super().__init__('colony_agent', **kwargs)
        config, seed, colony = colony_configuration(self)
        self.state_file = param(self, 'state_file', '',
                                "npz the agent's learners are written to at the end ('' = none)")
        self.agent = ColonyAgent(config, seed, colony)
        n_robots = int(config['colony.robots'])
        ns = self.get_namespace().lstrip('/')
        self.robot = int_param(self, 'robot', int(ns[2:]) - 1 if ns[:2] == 'cr' and
                               ns[2:].isdigit() else 0, 0, n_robots - 1,
                               "this robot's index in the colony (/cr1 is 0; default: its "
                               "namespace's)")
        try:
            key = parse_key(param(self, 'auth_key', '', "the colony's IR key, hex ('' = none)"))
        except ValueError as err:
            raise ParameterError(str(err)) from None
        self.link = GenomeLink(self.robot, n_robots, key, epoch=time.time_ns())
        self.mating: tuple[int, int] | None = None     # (step stamp, partner) while open
        self.held: list = []                            # frames waiting for a mating
        self.reported: ColonyGenome | None = None
        self.now_ns = 0
        self.inbox = Inbox(self.apply)
        self.counters.update(views=0, decisions=0, repeated_views=0, events=0, births=0,
                             matings=0, captures=0, events_repeated=0, genomes_received=0,
                             frames_dropped=0)
        self.pending: dict[int, ColonyView] = {}      # step -> the view waiting for events
        self.answered: tuple[int, ColonyDecision] | None = None
        self.decision_pub = self.create_publisher(ColonyDecision, 'colony/decision', STEP_QUEUE)
        self.create_subscription(ColonyView, 'colony/view', self.on_view, STEP_QUEUE)
        self.create_subscription(ColonyEvent, 'colony/event', self.on_event, EVENT_HISTORY)
        self.tx_pub = self.create_publisher(IrFrame, 'ir/tx', STEP_QUEUE)
        self.genome_pub = self.create_publisher(ColonyGenome, 'colony/genome', STEP_QUEUE)
        self.create_subscription(IrFrame, 'ir/rx', self.on_frame, STEP_QUEUE)

    def on_event(self, msg: ColonyEvent) -> None:
        self.inbox.put(int(msg.sequence), msg)
        self.counters['events_repeated'] = self.inbox.repeated
        self.act()

    def apply(self, msg: ColonyEvent) -> bool:
        """Learn from one event, or refuse it (False: its sequence number stays open)."""
        if msg.kind == ColonyEvent.BORN:
            reason = check_genome(list(msg.genome))
            if reason is not None:
                self.reject('genome', f'agent {msg.agent}: {reason}: {list(msg.genome)}')
                return False
            self.agent.born(list(msg.genome), int(msg.agent))
            self.link.carry(self.agent.genome)
            self.counters['births'] += 1
        elif self.agent.agent != msg.agent:
            self.reject('wrong_agent', f'event {msg.kind} of agent {msg.agent} (this robot '
                                       f'carries {self.agent.agent})')
            return False
        elif msg.kind == ColonyEvent.MATED:
            self.agent.mated()
            self.counters['matings'] += 1
            self.mating = (stamp_ns(msg.header.stamp), int(msg.other))
            self.now_ns = max(self.now_ns, self.mating[0])
            if msg.initiator:
                self.transmit(self.link.initiate(self.mating[0]))
            held, self.held = self.held, []
            for frame in held:
                self.on_frame(frame)
        elif msg.kind == ColonyEvent.CAPTURED:
            self.agent.captured()
            self.counters['captures'] += 1
        else:
            self.reject('event', f'kind {msg.kind}')
            return False
        self.counters['events'] += 1
        return True

    # -- genes over IR ---------------------------------------------------------------------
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
            header=Header(stamp=msg.header.stamp), step=self.agent_step(stamp),
            agent=max(self.agent.agent, 0), partner=received.partner,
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

    @staticmethod
    def agent_step(stamp: int) -> int:
        return stamp // STEP_NS

    def on_view(self, msg: ColonyView) -> None:
        self.counters['views'] += 1
        if self.answered is not None and msg.step == self.answered[0]:
            self.counters['repeated_views'] += 1
            self.decision_pub.publish(self.answered[1])
            return
        if self.answered is not None and msg.step < self.answered[0]:
            return                          # a repeat of an older step: long answered
        if not (0.0 <= msg.energy <= 1.0) or any(
                math.isnan(v) for v in (msg.angle, msg.size) if msg.feature) or any(
                math.isnan(v) for v in (msg.battery_angle, msg.battery_size)
                if msg.battery_seen >= 0):
            self.reject('view', f'step {msg.step}: energy {msg.energy}, feature {msg.feature} '
                                f'({msg.angle}, {msg.size}), pack {msg.battery_seen}')
            return
        self.pending[int(msg.step)] = msg
        self.act()

    def act(self) -> None:
        """Answer the oldest waiting view once the events before it are applied."""
        while self.pending:
            step = min(self.pending)
            view = self.pending[step]
            if not self.inbox.ready_for(int(view.events)):
                return
            del self.pending[step]
            if view.agent != self.agent.agent:
                self.reject('wrong_agent', f'view of step {step} for agent {view.agent} (this '
                                           f'robot carries {self.agent.agent})')
                continue
            action, attempt, behaviour = self.agent.step(float(view.energy), view_values(view))
            decision = ColonyDecision(header=Header(stamp=view.header.stamp,
                                                    frame_id=view.header.frame_id),
                                      step=step, agent=self.agent.agent, action=action,
                                      attempt=attempt, behaviour=behaviour)
            self.answered = (step, decision)
            self.counters['decisions'] += 1
            self.decision_pub.publish(decision)

    def on_shutdown(self) -> None:
        if self.state_file and self.agent.agent >= 0:
            bank = self.agent.bank
            os.makedirs(os.path.dirname(os.path.abspath(self.state_file)), exist_ok=True)
            np.savez(self.state_file, agent=self.agent.agent, genome=self.agent.genome,
                     counters=json.dumps(self.counters),
                     theta=np.stack([bank.theta[m] for m in range(2)]),
                     n_steps=np.array([bank.state[m]['n_steps'] for m in range(2)]))
        super().on_shutdown()


def main(args=None):
    return run(ColonyAgentNode, args)
