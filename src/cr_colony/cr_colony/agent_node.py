"""colony_agent: one colony robot's learner (its forage and mate learners and its genome).

The agent is ``cr_evolution.agent.ColonyAgent``: the array engine's own code for one agent
(the behaviour its energy selects, the shaping reward, Sarsa(lambda) of each behaviour's
learner, eqs. 3-8), with the seed and colony of the run (``colony_configuration``), so that
it decides as the same agent does in the array engine. It is the robot's learner, beside
its ``vision``, ``wheels`` and ``colony_ir_link``. Relative names, for one
robot namespace::

    colony/view      cr_interfaces/ColonyView      the step, the agent, its energy, the events
                                                   before it
    colony/sight     cr_interfaces/ColonySight     what the robot's vision found in the
                                                   step's camera image
    colony/event     cr_interfaces/ColonyEvent     mated, captured, born, in sequence
    colony/decision  cr_interfaces/ColonyDecision  -> the answer to each step (the wheels
                                                   drive it, the simulator takes its attempt)

A step is decided once its view and its sight (the same stamp) are in and every event sent
before the view is applied. The agent acts on its vision's sight, never on what the view
says the world computed of it (the world's own record, for comparison).

Events are applied in their sequence, each once (cr_colony.inbox.Inbox: the simulator's
history handed again to a late joiner is not applied twice); a view waits until every event
sent before it is applied. A birth starts a new agent with the genome the event carries, in
the same node: zero weights, its genes as its learners' meta-parameters. A refused event
does not use up its sequence number: the simulator's event of that number is still
applied. A view of a step already answered (a retransmission) gets the same decision
again. Refused and counted
(``rejected_<why>``), changing nothing: a genome out of its ranges or malformed (``genome``,
cr_evolution.genome.check_genome), a view for another agent than the one living here
(``wrong_agent``), a view with an energy outside [0, 1] (``view``), a sight with a feature
out of range or a NaN where a value must be (``sight``). At the end (shutdown) the agent's
learners and counters go to ``state_file`` (npz).

    ros2 run cr_colony colony_agent --ros-args -r __ns:=/cr1
"""
from __future__ import annotations

import json
import math
import os

from cr_common.node import EVENT_HISTORY, GraphNode, param, run, stamp_ns, STEP_QUEUE
from cr_common.robots import STEP_NS
from cr_evolution.agent import ColonyAgent
from cr_interfaces.msg import ColonyDecision, ColonyEvent, ColonySight, ColonyView
import numpy as np
from std_msgs.msg import Header

from .inbox import Inbox, newborn_genes
from .params import colony_configuration, robot_param

#: Sights and views kept for steps not answered yet; beyond, the one farthest ahead goes
#: (counted): a flood of forged ones of future steps can neither push out the open step's
#: nor grow the node's memory.
WAITING_KEPT = 8


def sight_values(msg: ColonySight) -> np.ndarray:
    """The values of ``cr_sim.colony.look`` an agent reads (``engine.decide``), from a sight:
    what is seen of a robot (1-3) and whether a pack is seen, and its angle and size (4-6);
    the indices of the robot and pack seen, which no agent reads, are -1 and 0.
    """
    return np.array([-1.0, msg.feature, msg.angle, msg.size, 0.0 if msg.battery_seen else -1.0,
                     msg.battery_angle, msg.battery_size, 0.0], dtype=float)


def sight_ok(msg: ColonySight) -> bool:
    """A feature of 0..2, and finite values in [0, 1] wherever something is seen."""
    def unit(*values):
        return all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in values)
    return msg.feature <= 2 and (msg.feature == 0 or unit(msg.angle, msg.size)) and (
        not msg.battery_seen or unit(msg.battery_angle, msg.battery_size))


class ColonyAgentNode(GraphNode):

    def __init__(self, **kwargs):
        super().__init__('colony_agent', **kwargs)
        config, seed, colony = colony_configuration(self)
        self.state_file = param(self, 'state_file', '',
                                "npz the agent's learners are written to at the end ('' = none)")
        self.agent = ColonyAgent(config, seed, colony)
        self.robot = robot_param(self, int(config['colony.robots']))
        self.inbox = Inbox(self.apply)
        self.counters.update(views=0, sights=0, decisions=0, repeated_views=0, events=0,
                             births=0, matings=0, captures=0, events_repeated=0,
                             dropped_ahead=0)
        self.pending: dict[int, ColonyView] = {}      # step -> the view waiting for events
        self.sights: dict[int, ColonySight] = {}      # step -> its sight
        self.answered: tuple[int, ColonyDecision] | None = None
        self.decision_pub = self.create_publisher(ColonyDecision, 'colony/decision', STEP_QUEUE)
        self.create_subscription(ColonyView, 'colony/view', self.on_view, STEP_QUEUE)
        self.create_subscription(ColonySight, 'colony/sight', self.on_sight, STEP_QUEUE)
        self.create_subscription(ColonyEvent, 'colony/event', self.on_event, EVENT_HISTORY)

    def on_event(self, msg: ColonyEvent) -> None:
        self.inbox.put(int(msg.sequence), msg)
        self.counters['events_repeated'] = self.inbox.repeated
        self.act()

    def apply(self, msg: ColonyEvent) -> bool:
        """Learn from one event, or refuse it (False: its sequence number stays open)."""
        if msg.kind == ColonyEvent.BORN:
            genes = newborn_genes(msg, self.reject)
            if genes is None:
                return False
            self.agent.born(genes, int(msg.agent))
            self.counters['births'] += 1
        elif self.agent.agent != msg.agent:
            self.reject('wrong_agent', f'event {msg.kind} of agent {msg.agent} (this robot '
                                       f'carries {self.agent.agent})')
            return False
        elif msg.kind == ColonyEvent.MATED:
            self.agent.mated()
            self.counters['matings'] += 1
        elif msg.kind == ColonyEvent.CAPTURED:
            self.agent.captured()
            self.counters['captures'] += 1
        else:
            self.reject('event', f'kind {msg.kind}')
            return False
        self.counters['events'] += 1
        return True

    def on_sight(self, msg: ColonySight) -> None:
        self.counters['sights'] += 1
        step = stamp_ns(msg.header.stamp) // STEP_NS
        if self.answered is not None and step <= self.answered[0]:
            return                          # the vision of a step sent again: answered
        if not sight_ok(msg):
            self.reject('sight', f'step {step}: feature {msg.feature} ({msg.angle}, '
                                 f'{msg.size}), pack {msg.battery_seen} ({msg.battery_angle},'
                                 f' {msg.battery_size})')
            return
        self.sights.setdefault(step, msg)          # the first one of a step stays
        self.keep_nearest(self.sights)
        self.act()

    def on_view(self, msg: ColonyView) -> None:
        self.counters['views'] += 1
        if self.answered is not None and msg.step == self.answered[0]:
            self.counters['repeated_views'] += 1
            self.decision_pub.publish(self.answered[1])
            return
        if self.answered is not None and msg.step < self.answered[0]:
            return                          # a repeat of an older step: long answered
        if not (0.0 <= msg.energy <= 1.0):
            self.reject('view', f'step {msg.step}: energy {msg.energy}')
            return
        self.pending[int(msg.step)] = msg
        self.keep_nearest(self.pending)
        self.act()

    def keep_nearest(self, waiting: dict) -> None:
        """At most WAITING_KEPT of ``waiting`` (step -> message): the farthest ahead go."""
        while len(waiting) > WAITING_KEPT:
            del waiting[max(waiting)]
            self.counters['dropped_ahead'] += 1

    def act(self) -> None:
        """Answer the oldest waiting view once its sight is in and the events before it are
        applied.
        """
        while self.pending:
            step = min(self.pending)
            view = self.pending[step]
            if step not in self.sights or not self.inbox.ready_for(int(view.events)):
                return
            del self.pending[step]
            if view.agent != self.agent.agent:
                self.reject('wrong_agent', f'view of step {step} for agent {view.agent} (this '
                                           f'robot carries {self.agent.agent})')
                continue
            action, attempt, behaviour = self.agent.step(float(view.energy),
                                                         sight_values(self.sights[step]))
            for older in [s for s in self.sights if s <= step]:
                del self.sights[older]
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
