"""Lockstep: sim time k x 200 ms, every step a barrier; the timekeeper of cr_sim.sim_node.

* The simulator's ``lockstep`` mode (the default): it publishes ``/clock``; step k is sim time
k x 200 ms. Each step is a barrier: the node publishes both images of step k and advances
only when both wheel commands stamped k have arrived and the IR channel of the step is
quiet (each link has handled decision k, every frame it says it sent has arrived, every
frame relayed to it has been handled: ``ir/status``); a trial ends in a mating when the
receiver's link reports one in the step. Inputs are taken in a fixed order
whatever their arrival order, and nothing depends on a wall-clock timeout, so the same seed
gives the batch engine's trials (vision 'rendered'). A step still open after
``retransmit_after`` s of wall time (then 2x, 3x ... that, at most ``retransmit_max``) is
sent again: its ``/clock``, both images, and every IR frame the channel passed in the step
(the nodes answer a repeated input with their outputs for it; a frame emitted again is
relayed again when it passed, never drawn twice). Messages are recognised by their step's
stamp, so a lost one only costs time and a duplicate is ignored: retransmission affects
liveness, never results. The /clock goes with them because the nodes refuse an input
stamped ahead of their clock: one whose /clock was lost (or set back by a forged one) gets
it again. Frames a link says it sent that have not come after ``CLAIM_PATIENCE`` repeats
were never sent (a forged status): they are dropped and counted (``rejected_claims``), so
that no message can hold a step forever.
"""
from __future__ import annotations

import time
from typing import TYPE_CHECKING

from cr_common.node import ns_stamp, stamp_ns, STEP_QUEUE
from cr_common.robots import RECEIVER, SENDER, STEP_NS, STEP_SECONDS
from cr_interfaces.msg import IrFrame, IrStatus
from geometry_msgs.msg import TwistStamped
from rosgraph_msgs.msg import Clock as ClockMsg

if TYPE_CHECKING:
    from cr_sim.sim_node import SimulatorNode

ROBOTS = (SENDER, RECEIVER)
#: Repeats of a step after which frames an IR link claims to have sent, and that never came,
#: are dropped (the link re-sends its frames with every repeat).
CLAIM_PATIENCE = 4


class Lockstep:
    """Sim time k x 200 ms; every step a barrier (module doc)."""

    def __init__(self, node: 'SimulatorNode'):
        self.node = node
        self.clock_pub = node.create_publisher(ClockMsg, '/clock', STEP_QUEUE)
        self.step_ns = 0
        self.open = False          # a step is being collected
        self.sent_wall = 0.0
        self.retransmits = 0
        self.views = [None, None]
        self.clear()
        node.create_timer(0.05, self.on_retransmit_tick, clock=node.wall)

    def clear(self) -> None:
        """What the barrier of a step collects, per robot."""
        self.commands = [None, None]       # the step's wheel command
        self.decided = [False, False]      # its IR link handled the step's decision
        self.seen = [set(), set()]         # frames that came from its IR link (seq, kind)
        self.passed = [{}, {}]             # of those, the frames the channel passed: msg
        self.sent = [set(), set()]         # frames its IR link says it sent (seq, kind)
        self.relayed = [set(), set()]      # frames relayed to it (from, seq, kind)
        self.handled = [set(), set()]      # frames its IR link says it handled
        self.mated = False                 # the receiver's link verified the link

    def stamp(self):
        return ns_stamp(self.step_ns)

    def clock_ns(self) -> int:
        return self.step_ns

    def set_clock(self, ns: int) -> None:
        self.step_ns = int(ns)

    def replace(self) -> None:
        """Before a trial is placed again: a new stamp for its first step (the receiver's
        matings so far are not this trial's: SimulatorNode.matings_seen_are_old).
        """
        self.open = False
        self.step_ns += STEP_NS

    def start_trial(self) -> None:
        self.start_step()

    def stop_trial(self) -> None:
        self.open = False

    def resend_clock(self) -> None:
        """/clock again (with a START or an END sent again, and before the START of a trial
        placed again): a node whose clock is behind (a forged /clock set it back, or the
        graph's time moved on when the simulator was started again) would otherwise refuse
        the event as one from the future.
        """
        self.clock_pub.publish(ClockMsg(clock=self.stamp()))

    def start_step(self) -> None:
        stamp = self.stamp()
        self.clear()
        self.clock_pub.publish(ClockMsg(clock=stamp))
        self.views = [self.node.publish_view(i, stamp, tf=False) for i in ROBOTS]
        self.node.views.publish_tf()          # both robots' transforms in one /tf
        for i in ROBOTS:
            self.node.sim.frame_taken(i)
        self.open = True
        self.sent_wall = time.monotonic()
        self.retransmits = 0

    def on_retransmit_tick(self) -> None:
        node = self.node
        if not self.open or time.monotonic() - self.sent_wall < min(
                node.retransmit_after * (1 + self.retransmits), node.retransmit_max):
            return
        self.sent_wall = time.monotonic()
        if self.retransmits == 0:
            node.counters['steps_retransmitted'] += 1
        self.retransmits += 1
        node.counters['retransmits'] += 1
        # the step's clock (module doc), the same images again, and the frames that passed
        self.clock_pub.publish(ClockMsg(clock=self.stamp()))
        for i in ROBOTS:
            node.image_pubs[i].publish(self.views[i])
        for i in ROBOTS:
            for msg in self.passed[i].values():
                node.rx_pubs[1 - i].publish(msg)
        if self.retransmits >= CLAIM_PATIENCE:
            self.drop_unmatched_claims()

    def drop_unmatched_claims(self) -> None:
        """Frames a link said it sent that have not come through so many repeats (in which
        the link sends them again) were never sent: a forged status. Dropped and counted.
        """
        for i in ROBOTS:
            missing = self.sent[i] - self.seen[i]
            if missing:
                self.node.counters['rejected_claims'] += len(missing)
                self.node.get_logger().warn(
                    f'{self.node.ns[i]}: frames {sorted(missing)} claimed, never sent: dropped',
                    throttle_duration_sec=5.0)
                self.sent[i] -= missing
        self.maybe_advance()

    def of_this_step(self, msg) -> bool:
        if self.open and stamp_ns(msg.header.stamp) == self.step_ns:
            return True
        self.node.counters['stale'] += 1
        return False

    def on_command(self, i: int, msg: TwistStamped, info=None) -> None:
        v = self.node.valid_command(i, msg)
        if v is None or not self.of_this_step(msg):
            return
        if self.commands[i] is None:
            self.commands[i] = v
            self.maybe_advance()

    def on_ir_frame(self, i: int, msg: IrFrame) -> None:
        """A frame emitted by robot i in this step: the channel passes it or drops it."""
        if not self.of_this_step(msg):
            return
        key = (msg.sequence, msg.kind)
        if key in self.seen[i]:    # the same frame again (sent again for a repeated step):
            if key in self.passed[i]:      # relayed again, the channel drawn once
                self.node.counters['ir_relayed_again'] += 1
                self.node.rx_pubs[1 - i].publish(self.passed[i][key])
            return
        self.seen[i].add(key)
        passed = self.node.sim.passes(i)
        if passed:
            self.relayed[1 - i].add((msg.from_id, msg.sequence, msg.kind))
            self.passed[i][key] = msg
        self.node.relay(i, msg, passed)
        self.maybe_advance()

    def on_ir_status(self, i: int, msg: IrStatus, mated: bool) -> None:
        if not self.of_this_step(msg):
            return
        if i == RECEIVER and mated:
            self.mated = True
        if msg.input == IrStatus.DECISION:
            self.decided[i] = True
        elif msg.input == IrStatus.FRAME:
            self.handled[i].add((msg.rx_from, msg.rx_sequence, msg.rx_kind))
        self.sent[i].update(zip(msg.tx_sequences, msg.tx_kinds))
        self.maybe_advance()

    def ir_quiet(self) -> bool:
        """Each link has handled the step's decision, every frame it sent has come to the
        channel, every frame relayed to it has been handled (frames nobody relayed -- forged
        ones -- do not hold the step up).
        """
        return all(self.decided[i] and self.sent[i] <= self.seen[i]
                   and self.relayed[i] <= self.handled[i] for i in ROBOTS)

    def maybe_advance(self) -> None:
        if not self.open or None in self.commands or not self.ir_quiet():
            return
        self.open = False
        node = self.node
        node.counters['steps'] += 1
        self.step_ns += STEP_NS
        if self.mated:
            node.end_trial(truncated=False)
            return
        node.drive(self.commands, STEP_SECONDS)
        if node.sim.at_step_cap:
            node.end_trial(truncated=True)
        else:
            self.start_step()

    def diagnostics(self) -> dict:
        """What the open step waits for (all 0 when nothing holds it): robots whose wheel
        command or IR link's handling of the decision is missing, frames a link claimed that
        have not come, frames relayed to a link that it has not reported.
        """
        if not self.open:
            return {'step_open': 0}
        return {'step_open': 1, 'step_retransmits': self.retransmits,
                'waiting_commands': sum(c is None for c in self.commands),
                'waiting_decisions': sum(not d for d in self.decided),
                'waiting_claimed_frames': sum(len(self.sent[i] - self.seen[i]) for i in ROBOTS),
                'waiting_relayed_frames': sum(len(self.relayed[i] - self.handled[i])
                                              for i in ROBOTS)}
