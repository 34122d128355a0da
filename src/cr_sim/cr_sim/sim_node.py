"""simulator: the world of the mating task as a node, standing in for the two robots' hardware.

A thin shell on :class:`cr_sim.simulator.Simulator` (world, cameras, IR channel, trial clock).
For each robot namespace (``robots``, sender first) it publishes what the robot's driver would
(docs/hardware.md; :mod:`cr_sim.views`): ``<ns>/camera/image_raw`` (sensor_msgs/Image rgb8,
frame ``<ns>/camera``) with ``<ns>/camera/camera_info``, ``<ns>/odom`` (nav_msgs/Odometry),
``/tf`` and ``/tf_static``, and ``<ns>/pose`` (geometry_msgs/PoseStamped, frame ``map``,
ground truth); ``~/markers`` (visualization_msgs/MarkerArray, latched, once; the robots in
their own frames); takes ``<ns>/cmd_vel`` (geometry_msgs/TwistStamped, frame ``<ns>/base_link``,
turned into wheel speeds by :func:`cr_common.diff_drive.wheels_from_twist`); and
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
counted on ``/diagnostics`` as ``rejected_<why>``: a velocity command that is not finite, has
a component a differential drive cannot follow, or needs a wheel beyond
``world.max_wheel_speed`` (``command``), or that carries another frame than the robot's
base's (``frame``); an IR status with an unknown input or impossible frames (``status``); a status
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
``resume:=true`` it goes on from there: a trial in progress is placed again (after the END of
the trial before it, sent again: a slower reader, the recorder, may have lost it with the
killed simulator), an ended one's END is sent again (until both learners' books are in), and
sim time starts past anything the dead simulator could have stamped (the trial's start +
``trial.max_steps`` + 2 steps). A learner that answers an END with books of the trial
before, stamped as that END, did not run the trial (it was started again after the END;
cr_learner.learner_node): the ended trial is placed again, the same way, and counted once. A
state file that cannot be read or is not one (``cr_sim.simulator.read_state``) stops the node
at its start with one line naming it (exit code 2).

Two modes (parameter ``mode``), two small classes over the same shell, the node's
``timekeeper``: :class:`cr_sim.lockstep.Lockstep` (``lockstep``, default: sim time k x 200 ms,
every step a barrier, the batch engine's trials) and :class:`cr_sim.realtime.Realtime`
(``realtime``: the graph's clock at ``real_time_factor`` x the wall, asynchronous cameras);
their modules say how each works.

    ros2 run cr_sim simulator --ros-args -p seed:=1 -p trials:=300
"""
from __future__ import annotations

from collections import deque
import os
import sys
import time
from typing import Optional

from cr_common.diff_drive import wheels_from_twist
from cr_common.faults import FAULTY_SUFFIX
from cr_common.node import (EVENT_HISTORY, float_param, GraphNode, int_param, LATCHED,
                            ns_stamp, param, ParameterError, run, stamp_ns, STEP_QUEUE,
                            subscribe_with_info)
from cr_common.robots import NAMESPACES, RECEIVER, SENDER, STEP_NS
from cr_common.validate import (BOOKS_REASONS, COMMAND_REASONS, FUTURE_TOLERANCE, STATUS_REASONS,
                                validate_books, validate_frame, validate_ir_status,
                                validate_matings, validate_twist)
from cr_interfaces.msg import IrFrame, IrStatus, TrialBooks, TrialEvent
from cr_interfaces.srv import ResetTrial
from cr_sim.lockstep import Lockstep
from cr_sim.realtime import Realtime
from cr_sim.simulator import (MAX_EXPERIMENT, MAX_SEED, MAX_TRIALS, read_state, Simulator,
                              write_state)
from cr_sim.startup import StartUp, world_configuration
from cr_sim.views import robot_frames, WorldViews
from geometry_msgs.msg import TwistStamped
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from std_msgs.msg import Header
from std_srvs.srv import SetBool

MODES = ('lockstep', 'realtime')
ROBOTS = (SENDER, RECEIVER)
#: IR frames relayed to each robot that its link may cite as the one that gave a mating.
RECENT_RELAYED = 64


class SimulatorNode(StartUp, GraphNode):
    """What both modes share: parameters, topics, the IR channel, trials and their books."""

    def __init__(self, **kwargs):
        super().__init__('simulator', **kwargs)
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
        self.sim.warm_up()         # its first frames on time (Simulator.warm_up)
        self.max_speed = task.world.max_wheel_speed
        self.wheel_base = task.world.wheel_base
        markers = param(self, 'markers', True,
                        '~/markers: the arena, and each robot in its frames (latched, once)')

        self.ns = [r.rstrip('/') for r in robots]
        self.base_frames = [robot_frames(n)['base_link'] for n in self.ns]
        self.counters = {'steps': 0, 'trials': 0, 'retransmits': 0, 'steps_retransmitted': 0,
                         'ir_relayed': 0, 'ir_relayed_again': 0, 'ir_dropped': 0, 'stale': 0,
                         'clock_jumps': 0, 'rejected_claims': 0, 'replaced': 0}
        self.counters.update({f'rejected_{why}': 0 for why in
                              (*COMMAND_REASONS, *STATUS_REASONS, *BOOKS_REASONS)})
        self.views = WorldViews(self, self.ns, task, markers)
        self.image_pubs = [r.image_pub for r in self.views.robots]
        self.rx_pubs = [self.create_publisher(IrFrame, f'{n}/ir/rx', STEP_QUEUE) for n in self.ns]
        self.event_pub = self.create_publisher(TrialEvent, '/trial_event', EVENT_HISTORY)
        self.books = [None, None]          # each learner's latest TrialBooks
        self.status = [None, None]         # each IR link's latest IrStatus
        self.epochs = [None, None]         # each IR link's session ...
        self.link_matings = [0, 0]         # ... its count of matings in it credited so far
        self.link_seen = [0, 0]            # ... and the highest count it reported
        self.recent_relayed = [deque(maxlen=RECENT_RELAYED) for _ in ROBOTS]
        for i, n in enumerate(self.ns):
            subscribe_with_info(self, TwistStamped, f'{n}/cmd_vel',
                                lambda m, info, i=i: self.on_command(i, m, info), STEP_QUEUE)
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
        end = getattr(self, 'end_event', None)      # the END before it, for a successor
        last = {} if end is None else {'last_end': {
            'trial': int(end.trial), 'steps': int(end.steps), 'truncated': bool(end.truncated),
            'stamp_ns': stamp_ns(end.header.stamp)}}
        self.save_state('running', **self.sim.counters(), **last)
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
            last = state.get('last_end')
            if last is not None:
                # the END before: a reader slower than the others (the recorder) may have
                # lost it with the simulator killed just after it; a reader that has it
                # answers it as the repeat it is
                self.end_event = TrialEvent(
                    header=Header(stamp=ns_stamp(last['stamp_ns'])), kind=TrialEvent.END,
                    trial=last['trial'], steps=last['steps'], truncated=last['truncated'])
                self.event_pub.publish(self.end_event)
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
    def publish_view(self, i: int, stamp, tf: bool = True):
        """Robot i's camera image at the current poses (its next frame), with its camera
        info, odometry, pose and (``tf``) transforms (cr_sim.views); the image message.
        """
        return self.views.publish(i, self.sim.image(i), self.sim.world.pose(i), stamp, tf)

    def drive(self, commands, dt: float) -> None:
        """The world ``dt`` s on with the (right, left) wheel speeds of each robot, and each
        robot's odometry with them.
        """
        self.sim.drive(commands, dt)
        for views, (right, left) in zip(self.views.robots, commands):
            views.drive(right, left, dt)

    def valid_command(self, i: int, msg: TwistStamped):
        """(right, left) wheel speeds of robot i's velocity command, or None (counted) when
        it is not one its base can follow or carries another frame than its base's.
        """
        why = (validate_twist(msg, self.max_speed, self.wheel_base)
               or validate_frame(msg.header, self.base_frames[i]))
        lin, ang = msg.twist.linear, msg.twist.angular
        if why is not None:
            self.reject(why, f'{self.ns[i]} cmd_vel linear ({lin.x}, {lin.y}, {lin.z}) angular '
                             f'({ang.x}, {ang.y}, {ang.z}) of frame {msg.header.frame_id!r} '
                             f'(wheels within {self.max_speed} m/s)')
            return None
        return wheels_from_twist(lin.x, ang.z, self.wheel_base)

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

    def on_command(self, i: int, msg: TwistStamped, info=None) -> None:
        self.timekeeper.on_command(i, msg, info)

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


def main(args=None):
    return run(SimulatorNode, args)


if __name__ == '__main__':
    sys.exit(main())
