"""simulator: the world of the mating task as a node, standing in for the two robots' hardware.

A thin shell on :class:`cr_sim.simulator.Simulator` (world, cameras, IR channel, trial clock).
For each robot namespace (``robots``, sender first) it publishes ``<ns>/camera/image_raw``
(sensor_msgs/Image rgb8, frame ``<ns>/camera``) and ``<ns>/pose`` (geometry_msgs/PoseStamped,
frame ``map``, ground truth); takes ``<ns>/wheels/cmd`` (cr_interfaces/WheelVelocities); and
is the IR channel between ``<ns>/ir/tx`` and the partner's ``ir/rx``: a frame passes or is
dropped by the IR geometry and the channel's draw of the step, nothing else -- the handshake
is the IR links' business. The simulator plays the experimenter too: it announces the trials
on ``/trial_event`` (START / END); a trial ends in a mating when the receiver's IR link reports
one (``<ns>/ir/status``); after each END it waits until both learners have published their
books of the trial (``<ns>/learner/trial``), then places the robots again. The first trial
starts once every link of a step is up, ``trial_event_subscribers`` nodes listen and, when a
``recorder`` node is named, once it has subscribed to every topic of ``recorded_topics`` and
that has held for ``RECORDER_SETTLE`` (the simulator sees the recorder's subscriptions; each
publisher of the graph must also have matched them, or its first messages miss the bag).
``~/reset_trial`` (cr_interfaces/ResetTrial) aborts the running trial.

Every input is checked (:mod:`cr_common.validate`) before it is used, and a refused one is
counted on ``/diagnostics`` as ``rejected_<why>``: a wheel command that is not finite or
beyond ``world.max_wheel_speed`` (``command``) or that carries another robot's camera frame
(``frame``); an IR status with an unknown input or impossible frames (``status``); a status
whose count of matings jumps or rises without a frame the channel relayed to that link
credits no mating and is counted (``matings``: only a handshake the channel carried ends a
trial in a mating), but still counts for its step's barrier; books that are
not of the trial in progress or the next (``books``). A wheel command stamped further ahead
of the clock than ``future_tolerance`` (realtime) is refused as ``future``.

Supervision (a node of the graph died and is started again; cr_bringup.graph_run): ``~/hold``
(std_srvs/SetBool) ``true`` stops the trial in progress at once (no further step); ``false``
lets the graph go on, and a trial that was stopped is *placed again*: a second START of the
same trial, stamped later than any step of the stopped run, the robots placed as at its start,
the same draws (the step and frame indices it began with). Its first step is sent only once
each learner's books answer that START (their stamp is its stamp; the START is sent again
while one is missing): a learner that has taken steps of the stopped run has then gone back to
its state at the trial's first START (cr_learner.learner_node), so the trial runs as it would
have, whatever the order in which the START and the states arrive. Each is counted
(``replaced`` on /diagnostics). With ``state_file`` set, the simulator writes where it is (the
trial, its draw indices, sim time) at every START and END; started again with
``resume:=true`` it goes on from there: a trial in progress is placed again, an ended one's END
is sent again (until both learners' books are in), and sim time starts past anything the dead
simulator could have stamped (the trial's start + ``trial.max_steps`` + 2 steps). A learner that
answers an END with books of the trial before, stamped as that END, did not run the trial (it
was started again after the END; cr_learner.learner_node): the ended trial is placed again,
the same way, and counted once. A state file
that cannot be read or is not one (``cr_sim.simulator.read_state``) stops the node at its
start with one line naming it (exit code 2).

Two modes (parameter ``mode``), two small classes over the same shell, the node's
``timekeeper``:

* :class:`Lockstep` (``lockstep``, default): publishes ``/clock``; step k is sim time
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
* :class:`Realtime` (``realtime``): the graph's clock, which the simulator publishes at
  ``real_time_factor`` x the wall's pace. Each robot's camera fires on its own 200 ms timer
  (the receiver ``control.receiver_phase`` behind), as on the asynchronous hardware; the world
  moves continuously with the latest wheel command of each robot (it is advanced to the
  present at every event, up to ``MAX_ADVANCE`` s at once: a longer jump of the clock moves
  nothing and is counted as ``clock_jumps``); IR frames are relayed as they arrive.

    ros2 run cr_sim simulator --ros-args -p seed:=1 -p trials:=300
"""
from __future__ import annotations

from collections import deque
import math
import os
import sys
import time
from typing import Optional

from cr_common.faults import FAULTY_SUFFIX
from cr_common.node import (EVENT_HISTORY, float_param, GraphNode, int_param, LATCHED, ns_stamp,
                            param, ParameterError, run, stamp_ns, STEP_QUEUE)
from cr_common.robots import NAMESPACES, RECEIVER, SENDER, STEP_NS, STEP_SECONDS
from cr_common.validate import (BOOKS_REASONS, COMMAND_REASONS, FUTURE_TOLERANCE, STATUS_REASONS,
                                validate_books, validate_frame, validate_ir_status,
                                validate_matings, validate_stamp, validate_wheels)
from cr_interfaces.msg import IrFrame, IrStatus, TrialBooks, TrialEvent, WheelVelocities
from cr_interfaces.srv import ResetTrial
from cr_sim.config import Config, ENTRIES, load
from cr_sim.simulator import (MAX_EXPERIMENT, MAX_SEED, MAX_TRIALS, read_state, REAL_TIME_FACTORS,
                              Simulator, write_state)
from geometry_msgs.msg import PoseStamped
import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Image
from std_msgs.msg import Header
from std_srvs.srv import SetBool

MODES = ('lockstep', 'realtime')
ROBOTS = (SENDER, RECEIVER)
#: Repeats of a step after which frames an IR link claims to have sent, and that never came,
#: are dropped (the link re-sends its frames with every repeat).
CLAIM_PATIENCE = 4
#: s of sim time the realtime world is moved at once at most (a longer jump of the clock is
#: not driven: World.step's own bound).
MAX_ADVANCE = 60.0
#: IR frames relayed to each robot that its link may cite as the one that gave a mating.
RECENT_RELAYED = 64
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


class SimulatorNode(GraphNode):
    """What both modes share: parameters, topics, the IR channel, trials and their books."""

    def __init__(self):
        super().__init__('simulator')
        self.mode = param(self, 'mode', 'lockstep', 'how time advances', MODES)
        seed = int_param(self, 'seed', 0, 0, MAX_SEED, "the study's seed (draw addresses)")
        experiment = int_param(self, 'experiment', 0, 0, MAX_EXPERIMENT,
                               'the experiment of the study (draw addresses)')
        trials = int_param(self, 'trials', 0, 0, MAX_TRIALS,
                           'trials to run, then exit 0 (0 = run until shut down)')
        robots = param(self, 'robots', list(NAMESPACES), 'namespaces: sender, receiver')
        if len(robots) != 2 or len(set(robots)) != 2:
            raise ParameterError(f"parameter 'robots' must name two namespaces, got {robots}")
        config = world_configuration(self)
        self.retransmit_after = float_param(self, 'retransmit_after', 0.5, 0.01, 60.0,
                                            's of wall time before a step is sent again')
        self.retransmit_max = float_param(self, 'retransmit_max', 5.0, 0.01, 600.0,
                                          's of wall time between retransmissions, at most')
        self.declare_parameter('faulty_topics', Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description='topics relayed by a fault proxy: their subscribers read '
                        f'<topic>{FAULTY_SUFFIX} (cr_common.faults)'))
        faulty = self.get_parameter_or('faulty_topics', None)
        self.faulty_topics = {t for t in (faulty.value if faulty is not None else None) or []
                              if t}
        self.event_subscribers = int_param(
            self, 'trial_event_subscribers', 2, 0, 100,
            'subscribers of /trial_event to wait for before the first trial (the learners, '
            'plus any observer that must see every trial, e.g. the experiment launcher)')
        self.recorder = param(self, 'recorder', '',
                              "fully qualified name of a recorder node ('' = none) that must "
                              'subscribe to each of recorded_topics before the first trial')
        self.declare_parameter('recorded_topics', Parameter.Type.STRING_ARRAY,
                               ParameterDescriptor(description='topics the recorder records'))
        recorded = self.get_parameter_or('recorded_topics', None)
        self.recorded_topics = [t for t in (recorded.value if recorded is not None else None)
                                or [] if t] if self.recorder else []
        self.future_tolerance = float_param(
            self, 'future_tolerance', FUTURE_TOLERANCE, 0.0, 3600.0,
            's a stamp may be ahead of the clock (realtime: wheel commands)')
        self.state_file = param(self, 'state_file', '',
                                "where the simulator writes where it is ('' = nowhere)")
        resume = param(self, 'resume', False, 'go on from state_file when it exists')
        self.camera_phase = config['control.receiver_phase']
        task = config.task('rendered')
        self.sim = Simulator(task, seed, experiment, trials)
        self.max_speed = task.world.max_wheel_speed

        self.ns = [r.rstrip('/') for r in robots]
        self.frame_ids = [f'{n.strip("/")}/camera' for n in self.ns]
        self.counters = {'steps': 0, 'trials': 0, 'retransmits': 0, 'steps_retransmitted': 0,
                         'ir_relayed': 0, 'ir_relayed_again': 0, 'ir_dropped': 0, 'stale': 0,
                         'clock_jumps': 0, 'rejected_claims': 0, 'replaced': 0}
        self.counters.update({f'rejected_{why}': 0 for why in
                              (*COMMAND_REASONS, *STATUS_REASONS, *BOOKS_REASONS)})
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.image_pubs = [self.create_publisher(Image, f'{n}/camera/image_raw', STEP_QUEUE)
                           for n in self.ns]
        self.pose_pubs = [self.create_publisher(PoseStamped, f'{n}/pose', STEP_QUEUE)
                          for n in self.ns]
        self.rx_pubs = [self.create_publisher(IrFrame, f'{n}/ir/rx', STEP_QUEUE) for n in self.ns]
        self.event_pub = self.create_publisher(TrialEvent, '/trial_event', EVENT_HISTORY)
        self.books = [None, None]          # each learner's latest TrialBooks
        self.status = [None, None]         # each IR link's latest IrStatus
        self.epochs = [None, None]         # each IR link's session ...
        self.link_matings = [0, 0]         # ... its count of matings in it credited so far
        self.link_seen = [0, 0]            # ... and the highest count it reported
        self.recent_relayed = [deque(maxlen=RECENT_RELAYED) for _ in ROBOTS]
        for i, n in enumerate(self.ns):
            self.create_subscription(WheelVelocities, f'{n}/wheels/cmd',
                                     lambda m, i=i: self.on_command(i, m), STEP_QUEUE)
            self.create_subscription(IrFrame, f'{n}/ir/tx',
                                     lambda m, i=i: self.on_ir_frame(i, m), STEP_QUEUE)
            self.create_subscription(IrStatus, f'{n}/ir/status',
                                     lambda m, i=i: self.on_ir_status(i, m), STEP_QUEUE)
            self.create_subscription(TrialBooks, f'{n}/learner/trial',
                                     lambda m, i=i: self.on_books(i, m), LATCHED)
        self.create_service(ResetTrial, '~/reset_trial', self.on_reset_trial)
        self.create_service(SetBool, '~/hold', self.on_hold)

        # starting -> running <-> between_trials -> finished; held: running -> interrupted
        # -> placing (START sent again, until both learners answer) -> running
        self.phase = 'starting'
        self.held = False
        self.done = False
        self.exit_code = 0
        self.ended_trial = -1
        self.trial_lost: Optional[int] = None     # the learner that did not run the ended trial
        self.ended_trial_start = -1               # the stamp of its START (-1: not known)
        self.started_wall = time.monotonic()
        self.ready_since: Optional[float] = None
        self.create_timer(0.05, self.on_tick, clock=self.wall)
        #: how time advances: Lockstep or Realtime (module doc)
        self.timekeeper = (Lockstep if self.mode == 'lockstep' else Realtime)(self)
        self.resumed = None
        if resume and self.state_file and os.path.exists(self.state_file):
            try:
                self.resumed = read_state(self.state_file)
            except ValueError as err:
                raise ParameterError(f'state_file {self.state_file!r}: it {err}; delete it to '
                                     'start afresh') from None
            self.counters['replaced'] = int(self.resumed.get('replaced', 0))
            self.timekeeper.set_clock(int(self.resumed['clock_ns'])
                                      + (self.sim.max_steps + 2) * STEP_NS)
            self.get_logger().info(f'resuming from {self.state_file}: {self.resumed}')

    # -- start-up: wait until both robots' nodes are there -----------------------------------
    def graph_ready(self) -> bool:
        if any(not self.recorder_subscribes(t) for t in self.recorded_topics):
            return False
        subscribers = self.subscribers
        for n in self.ns:
            # vision, wheels, ir_link and learner of each robot: every link of a control step
            if (subscribers(f'{n}/camera/image_raw') < 1 + self.recorded(f'{n}/camera/image_raw')
                    or self.count_publishers(f'{n}/wheels/cmd') < 1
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

    def on_tick(self) -> None:
        """Wall-clock housekeeping: the start, a trial placed again after a hold, and the END
        of a trial sent again while a learner's books of it are missing (a learner restarted,
        or the END was lost).
        """
        if self.held:
            return
        if self.phase not in ('starting', 'interrupted'):
            self.ready_since = None
        if self.phase == 'starting':
            if self.graph_settled():
                self.get_logger().info(
                    f'graph ready after {time.monotonic() - self.started_wall:.1f} s; '
                    f'{self.mode} mode, {self.sim.trials or "unlimited"} trials')
                if self.resumed is not None:
                    self.resume()
                else:
                    self.begin_trial()
        elif self.phase == 'interrupted':
            if self.graph_settled():
                self.replace_trial('the graph went on after a hold')
        elif self.phase == 'placing':
            waited = time.monotonic() - self.start_sent_wall
            if waited > self.retransmit_after * (1 + self.start_retransmits):
                self.start_retransmits += 1
                self.counters['retransmits'] += 1
                self.timekeeper.resend_clock()   # a learner's clock set back by a forged one
                self.event_pub.publish(self.start_event)
            self.maybe_run_placed()
        elif self.phase == 'between_trials':
            if self.trial_lost is not None:
                i, self.trial_lost = self.trial_lost, None
                self.counters['trials'] -= 1      # it ends again
                self.replace_trial(f'{self.ns[i]}/learner did not run it (started again after '
                                   'its END)')
                return
            waited = time.monotonic() - self.end_sent_wall
            if waited > self.retransmit_after * (1 + self.end_retransmits):
                self.end_retransmits += 1
                self.counters['retransmits'] += 1
                self.timekeeper.resend_clock()   # a learner's clock set back by a forged one
                self.event_pub.publish(self.end_event)
            self.maybe_begin_next_trial()

    # -- trials ------------------------------------------------------------------------------
    def begin_trial(self) -> None:
        self.sim.begin_trial()
        self.start_running()

    def start_running(self, again: bool = False) -> None:
        """Announce the trial the simulator is at (START) and run it; placed ``again``, only
        once both learners have answered its START (module doc).
        """
        self.save_state('running', **self.sim.counters())
        self.start_event = TrialEvent(header=self.header(), kind=TrialEvent.START,
                                      trial=self.sim.trial)
        if again:       # the graph's time moved on: the nodes get it before the START
            self.timekeeper.resend_clock()
        self.event_pub.publish(self.start_event)
        if not again:
            self.phase = 'running'
            self.start_trial()
            return
        self.phase = 'placing'
        self.start_sent_wall = time.monotonic()
        self.start_retransmits = 0
        self.maybe_run_placed()

    def maybe_run_placed(self) -> None:
        """Run the trial placed again once each learner's books answer its START (their
        stamp is the START's: the learner has gone back to the trial's start).
        """
        start = stamp_ns(self.start_event.header.stamp)
        if self.phase == 'placing' and not self.held and all(
                b is not None and b.next_trial == self.sim.trial
                and stamp_ns(b.header.stamp) >= start for b in self.books):
            self.phase = 'running'
            self.start_trial()

    def replace_trial(self, why: str) -> None:
        """Begin the trial in progress again from its start (module doc), counted."""
        self.counters['replaced'] += 1
        self.get_logger().warn(f'trial {self.sim.trial} placed again: {why}')
        self.sim.replace_trial()
        self.timekeeper.replace()
        self.matings_seen_are_old()
        self.start_running(again=True)

    def matings_seen_are_old(self) -> None:
        """Before a trial is placed again: the matings its links reported so far are not
        this trial's (none is credited again).
        """
        self.link_matings = list(self.link_seen)

    def resume(self) -> None:
        """Go on from the state a simulator before this one wrote (module doc)."""
        state, self.resumed = self.resumed, None
        if state['phase'] == 'running':
            self.sim.restore(state['trial'], state['step'], state['frames'])
            self.timekeeper.replace()
            self.matings_seen_are_old()
            self.counters['replaced'] += 1
            self.get_logger().warn(f'trial {self.sim.trial} placed again: the simulator was '
                                   'started again')
            self.start_running(again=True)
            return
        self.sim.restore(state['trial'], state['step'], state['frames'], begin=False,
                         start=(state.get('start_step'), state.get('start_frames')))
        self.counters['trials'] = int(state.get('trials', state['trial'] + 1))
        self.ended_trial = self.sim.trial
        self.end_event = TrialEvent(header=self.header(), kind=TrialEvent.END,
                                    trial=self.sim.trial, steps=int(state['steps']),
                                    truncated=bool(state['truncated']))
        self.phase = 'between_trials'
        self.event_pub.publish(self.end_event)
        self.end_sent_wall = time.monotonic()
        self.end_retransmits = 0
        self.maybe_begin_next_trial()

    def on_hold(self, request, response):
        """``true``: stop the trial in progress and begin no step or trial; ``false``: go on
        (a stopped trial is placed again once the graph is ready).
        """
        if request.data and not self.held:
            self.held = True
            if self.phase == 'running':
                self.stop_trial()
                self.phase = 'interrupted'
            self.get_logger().warn(f'held ({self.phase}, trial {self.sim.trial})')
        elif not request.data and self.held:
            self.held = False
            self.get_logger().info(f'released ({self.phase}, trial {self.sim.trial})')
            if self.phase == 'between_trials':
                self.maybe_begin_next_trial()
            elif self.phase == 'placing':
                self.maybe_run_placed()
        response.success = True
        response.message = f'{self.phase}, trial {self.sim.trial}'
        return response

    def save_state(self, phase: str, **values) -> None:
        """Write where the simulator is to ``state_file`` (atomically; a process killed
        outright leaves the last one whole).
        """
        if not self.state_file:
            return
        state = {'phase': phase, 'clock_ns': self.timekeeper.clock_ns(),
                 'trials': self.counters['trials'], 'replaced': self.counters['replaced'],
                 **values}
        write_state(self.state_file, state)

    def end_trial(self, truncated: bool) -> None:
        self.counters['trials'] += 1
        self.stop_trial()
        trial, steps = self.sim.trial, self.sim.trial_steps
        self.end_event = TrialEvent(header=self.header(), kind=TrialEvent.END, trial=trial,
                                    steps=steps, truncated=truncated)
        start = self.sim.counters()       # to place it again (a learner that lost it)
        self.save_state('between_trials', trial=trial, step=self.sim.step,
                        frames=list(self.sim.frames), steps=steps, truncated=truncated,
                        start_step=start['step'], start_frames=start['frames'])
        self.event_pub.publish(self.end_event)
        self.end_sent_wall = time.monotonic()
        self.end_retransmits = 0
        text = f'trial {trial}: {"truncated" if truncated else "mated"} after {steps} steps'
        if trial < 3:   # rclpy: one set of logging filters per call site
            self.get_logger().info(text)
        else:
            self.get_logger().info(text, throttle_duration_sec=5.0)
        self.phase = 'between_trials'
        self.ended_trial = trial
        # an answer to its START (stamped as the START) never asks for the trial again
        self.ended_trial_start = stamp_ns(self.start_event.header.stamp)
        self.maybe_begin_next_trial()

    def maybe_begin_next_trial(self) -> None:
        if self.held:
            return
        if self.sim.finished:
            if all(b is not None and b.next_trial > self.ended_trial for b in self.books):
                self.phase = 'finished'
                self.publish_diagnostics()
                self.get_logger().info(f'{self.sim.trials} trials done')
                self.done = True
            return
        if all(b is not None and b.next_trial > self.ended_trial for b in self.books):
            self.begin_trial()

    def on_books(self, i: int, msg: TrialBooks) -> None:
        # a simulator started again is at the trial it resumes, before it has restored it
        trial = int(self.resumed['trial']) if self.resumed is not None else self.sim.trial
        why = validate_books(msg, trial)
        if why is not None:
            self.reject(why, f'{self.ns[i]} books of trial {msg.trial}, next {msg.next_trial}, '
                             f'in trial {trial}')
            return
        if self.phase == 'placing':
            # only an answer to the START counts (a learner that went back answers with the
            # books of the trial before the one it had ended: module doc)
            if stamp_ns(msg.header.stamp) >= stamp_ns(self.start_event.header.stamp):
                self.books[i] = msg
        elif self.books[i] is None or msg.next_trial >= self.books[i].next_trial:
            self.books[i] = msg
        if self.phase == 'between_trials':
            stamp = stamp_ns(msg.header.stamp)
            if msg.next_trial == self.ended_trial and stamp >= stamp_ns(
                    self.end_event.header.stamp) and stamp > self.ended_trial_start:
                self.trial_lost = i       # placed again on the next tick (module doc)
            self.maybe_begin_next_trial()
        elif self.phase == 'placing':
            self.maybe_run_placed()

    def on_reset_trial(self, request, response):
        if self.phase != 'running':
            response.success, response.message = False, f'no trial running ({self.phase})'
            return response
        self.get_logger().info(f'reset_trial: {request.reason}')
        trial = self.sim.trial
        self.end_trial(truncated=True)
        response.success, response.trial = True, trial + 1
        response.message = f'trial {trial} aborted'
        return response

    # -- the world's outputs and inputs ------------------------------------------------------
    def publish_view(self, i: int, stamp) -> None:
        """Robot i's camera image at the current poses (its next frame) and its pose."""
        image = self.sim.image(i)
        h, w = image.shape[:2]
        msg = Image(height=h, width=w, encoding='rgb8', is_bigendian=0, step=3 * w)
        msg.header.stamp = stamp
        msg.header.frame_id = self.frame_ids[i]
        msg.data = image.tobytes()
        self.image_pubs[i].publish(msg)
        self.pose_pubs[i].publish(pose_msg(self.sim.world.pose(i), stamp))
        return msg

    def valid_command(self, i: int, msg: WheelVelocities):
        """(right, left) of robot i's wheel command, or None (counted) when it is not
        physical or carries another robot's frame.
        """
        why = validate_wheels(msg, self.max_speed) or validate_frame(msg.header,
                                                                     self.frame_ids[i])
        if why is not None:
            self.reject(why, f'{self.ns[i]} wheel command ({msg.right}, {msg.left}) of frame '
                             f'{msg.header.frame_id!r} (limit {self.max_speed} m/s)')
            return None
        return (msg.right, msg.left)

    def relay(self, i: int, msg: IrFrame, passed: bool) -> None:
        if passed:
            self.counters['ir_relayed'] += 1
            self.recent_relayed[1 - i].append((msg.from_id, msg.sequence, msg.kind))
            self.rx_pubs[1 - i].publish(msg)
        else:
            self.counters['ir_dropped'] += 1

    def on_ir_status(self, i: int, msg: IrStatus) -> None:
        why = validate_ir_status(msg)
        if why is not None:
            self.reject(why, f'{self.ns[i]} IR status: input {msg.input}, {len(msg.tx_kinds)} '
                             'frames sent')
            return
        mated, why = self.link_mated(i, msg)
        if why is not None:        # no mating credited; the status still counts for its step
            self.reject(why, f'{self.ns[i]} IR status: input {msg.input}, epoch {msg.epoch}, '
                             f'{msg.matings} matings, {self.link_matings[i]} known')
        self.status[i] = msg
        self.timekeeper.on_ir_status(i, msg, mated)

    def link_mated(self, i: int, msg: IrStatus) -> tuple[bool, Optional[str]]:
        """Did the handshake this status reports end in a mating, and why not credibly: its
        count of matings jumps (then taken as it is), or rises without a frame the channel
        relayed to this link ('matings'). A count below the known one is an older status come
        late (statuses of a step are sent again, and the transport may reorder them): no
        mating, nothing wrong. A later session (the link restarted) counts from 0; a link seen
        for the first time (this simulator was started again) or an earlier session has its
        count taken as it is.
        """
        known = self.epochs[i]
        if msg.epoch != known:
            self.epochs[i] = msg.epoch
            if known is None or msg.epoch < known:
                self.link_matings[i] = self.link_seen[i] = msg.matings
                return False, None
            self.link_matings[i] = self.link_seen[i] = 0
        self.link_seen[i] = max(self.link_seen[i], msg.matings)
        if msg.matings <= self.link_matings[i]:
            return False, None
        why = validate_matings(msg.epoch, msg.matings, self.epochs[i], self.link_matings[i])
        if why is not None:
            self.link_matings[i] = msg.matings
            return False, why
        if msg.input != IrStatus.FRAME or (msg.rx_from, msg.rx_sequence, msg.rx_kind) \
                not in self.recent_relayed[i]:
            return False, 'matings'
        self.link_matings[i] = msg.matings
        return True, None

    def start_trial(self) -> None:
        self.timekeeper.start_trial()

    def stop_trial(self) -> None:
        self.timekeeper.stop_trial()

    def on_command(self, i: int, msg: WheelVelocities) -> None:
        self.timekeeper.on_command(i, msg)

    def on_ir_frame(self, i: int, msg: IrFrame) -> None:
        self.timekeeper.on_ir_frame(i, msg)

    def header(self):
        return Header(stamp=self.timekeeper.stamp())

    def diagnostic_values(self) -> dict:
        return {**self.counters, 'phase': self.phase, **self.timekeeper.diagnostics()}

    def on_shutdown(self) -> None:
        """Before the process ends, wait (bounded) until every subscriber acknowledged the
        last trial events (the recorder too); then the final counters.
        """
        self.event_pub.wait_for_all_acked(Duration(seconds=5.0))
        super().on_shutdown()


class Lockstep:
    """Sim time k x 200 ms; every step a barrier (module doc)."""

    def __init__(self, node: SimulatorNode):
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
        self.views = [self.node.publish_view(i, stamp) for i in ROBOTS]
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

    def on_command(self, i: int, msg: WheelVelocities) -> None:
        if msg.watchdog:
            return         # lockstep waits for the step's own command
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
        node.sim.drive(self.commands, STEP_SECONDS)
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


class Realtime:
    """The graph's clock; asynchronous cameras; the world advanced at every event.

    The simulator publishes ``/clock`` itself, ``real_time_factor`` times faster than the wall
    (as Gazebo's real-time factor), in steps of ``clock_step`` seconds of sim time; every node of
    the graph runs with ``use_sim_time``, so every timer, delay and timeout of the graph (the
    cameras, the computational delay, the IR timeout, the wheels' watchdog) runs on that clock.
    """

    def __init__(self, node: SimulatorNode):
        self.node = node
        self.factor = float_param(node, 'real_time_factor', 1.0, *REAL_TIME_FACTORS,
                                  "realtime: sim seconds per wall second of the graph's clock")
        self.clock_step = float_param(node, 'clock_step', 0.005, 0.001, 0.05,
                                      'realtime: s of sim time between two /clock messages')
        self.clock_pub = node.create_publisher(ClockMsg, '/clock', STEP_QUEUE)
        self.wall_start = time.monotonic_ns()
        node.create_timer(self.clock_step / self.factor, self.publish_clock, clock=node.wall)
        self.latest = [(0.0, 0.0), (0.0, 0.0)]
        self.timing = [CommandTiming(), CommandTiming()]
        self.cameras = [None, None]
        self.last_ns = None
        self.trial_start_ns = 0

    def now_ns(self) -> int:
        """The graph's time: the simulator makes it, so it reads it from the wall and the
        factor, not from its own /clock (which reaches it late when the machine is busy).
        """
        return int((time.monotonic_ns() - self.wall_start) * self.factor)

    def publish_clock(self) -> None:
        self.clock_pub.publish(ClockMsg(clock=ns_stamp(self.now_ns())))

    def clock_ns(self) -> int:
        return int((time.monotonic_ns() - self.wall_start) * self.factor)

    def set_clock(self, ns: int) -> None:
        self.wall_start = time.monotonic_ns() - int(ns / self.factor)

    def replace(self) -> None:
        self.stop_trial()

    def stamp(self):
        return ns_stamp(self.now_ns())

    def advance(self) -> None:
        """Move the world from the last event to now with the commands in force."""
        now = self.now_ns()
        if self.last_ns is not None and now > self.last_ns and self.node.phase == 'running':
            dt = (now - self.last_ns) / 1e9
            if dt <= MAX_ADVANCE:
                self.node.sim.drive(self.latest, dt)
            else:                  # not a time the world can have moved through
                self.node.counters['clock_jumps'] += 1
        self.last_ns = now

    def start_trial(self) -> None:
        node = self.node
        self.latest = [(0.0, 0.0), (0.0, 0.0)]
        self.last_ns = self.trial_start_ns = self.now_ns()
        for timing in self.timing:
            timing.new_trial()
        self.cameras[SENDER] = node.create_timer(STEP_SECONDS, lambda: self.view(SENDER))
        receiver = node.create_timer(STEP_SECONDS, lambda: self.view(RECEIVER), autostart=False)
        self.cameras[RECEIVER] = receiver

        def first_receiver_frame():       # the receiver's cycle, camera_phase behind
            if self.cameras[RECEIVER] is receiver:
                receiver.reset()
                self.view(RECEIVER)
        node.create_oneshot(node.camera_phase, first_receiver_frame)
        self.view(SENDER)

    def resend_clock(self) -> None:
        """Nothing: the realtime /clock never stops."""

    def stop_trial(self) -> None:
        for k, timer in enumerate(self.cameras):
            if timer is not None:
                timer.cancel()
                self.node.destroy_timer(timer)
                self.cameras[k] = None

    def view(self, i: int) -> None:
        node = self.node
        if node.phase != 'running':
            return
        self.advance()
        if i == SENDER and node.sim.at_step_cap:
            node.end_trial(truncated=True)
            return
        node.publish_view(i, self.stamp())
        node.sim.frame_taken(i)
        if i == SENDER:
            node.counters['steps'] += 1

    def on_command(self, i: int, msg: WheelVelocities) -> None:
        if msg.watchdog:
            v = (0.0, 0.0)         # the robot's brain is silent: its wheels stop
        else:
            node = self.node
            v = node.valid_command(i, msg)
            if v is None:
                return
            why = validate_stamp(msg.header.stamp, self.now_ns(), node.future_tolerance)
            if why is not None:
                node.reject(why, f'{node.ns[i]} wheel command stamped '
                                 f'{stamp_ns(msg.header.stamp)} ns, clock {self.now_ns()} ns')
                return
            stamp = stamp_ns(msg.header.stamp)
            if node.phase == 'running' and stamp >= self.trial_start_ns:
                # a control period of this trial, not a pause between two
                self.timing[i].command(self.now_ns(), stamp)
        self.advance()
        self.latest[i] = v

    def on_ir_frame(self, i: int, msg: IrFrame) -> None:
        if self.node.phase != 'running':
            return
        self.advance()
        self.node.relay(i, msg, self.node.sim.passes(i))

    def on_ir_status(self, i: int, msg: IrStatus, mated: bool) -> None:
        if i == RECEIVER and mated and self.node.phase == 'running':
            self.node.end_trial(truncated=False)

    def diagnostics(self) -> dict:
        values = {}
        for i, timing in enumerate(self.timing):
            values.update({f'{self.node.ns[i].strip("/")}_{k}': v
                           for k, v in timing.summary().items()})
        return values


class CommandTiming:
    """Realtime: how long a camera frame takes to become a wheel command, and how regular the
    commands are (the 200 ms control period of a robot as the world sees it).
    """

    def __init__(self, keep: int = 20000):
        self.latency_ns = deque(maxlen=keep)
        self.period_ns = deque(maxlen=keep)
        self.last_ns = None

    def new_trial(self) -> None:
        """The pause between two trials is not a control period."""
        self.last_ns = None

    def command(self, now_ns: int, stamp_ns: int) -> None:
        self.latency_ns.append(now_ns - stamp_ns)
        if self.last_ns is not None:
            self.period_ns.append(now_ns - self.last_ns)
        self.last_ns = now_ns

    def summary(self) -> dict:
        if len(self.period_ns) < 2:
            return {}
        lat = np.array(self.latency_ns) / 1e6
        per = np.array(self.period_ns) / 1e6
        return {'latency_p50_ms': round(float(np.percentile(lat, 50)), 3),
                'latency_p99_ms': round(float(np.percentile(lat, 99)), 3),
                'period_mean_ms': round(float(per.mean()), 3),
                'period_jitter_p99_ms': round(float(np.percentile(np.abs(per - 200.0), 99)), 3),
                'commands': len(self.latency_ns)}


def pose_msg(pose, stamp) -> PoseStamped:
    x, y, yaw = (float(v) for v in pose)
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = 'map'
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def main(args=None):
    return run(SimulatorNode, args)


if __name__ == '__main__':
    sys.exit(main())
