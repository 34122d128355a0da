"""simulator: the world of the mating task as a node, standing in for the two robots' hardware.

Wraps :class:`cr_sim.mating_task.MatingTask` (world, cameras, IR geometry, trial procedure:
all of it is there). For each robot namespace (``robots``, sender first) it publishes
``<ns>/camera/image_raw`` (sensor_msgs/Image rgb8, frame ``<ns>/camera``) and ``<ns>/pose``
(geometry_msgs/PoseStamped, frame ``map``, ground truth); takes ``<ns>/wheels/cmd``
(cr_interfaces/WheelVelocities) and ``<ns>/learner/decision``; is the IR channel between
``<ns>/ir/tx`` and the partner's ``ir/rx``, relaying a frame only when the IR geometry
allows; and runs the trials, announced on ``/trial_event`` (TrialEvent START/END; the first
trial starts once ``trial_event_subscribers`` nodes listen and, when a ``recorder`` node is
named, once it has subscribed to every topic of ``recorded_topics``: the bag then holds every
message from the first step on).
``~/reset_trial`` (cr_interfaces/ResetTrial) aborts the running trial.

Two modes (parameter ``mode``):

* ``lockstep`` (default): publishes ``/clock``. Step k is sim time k x 200 ms; the node
  publishes both images of step k and advances only when both robots' decision and wheel
  command stamped with step k have arrived and any IR exchange of the step has settled:
  the sender's attempt (``Decision.attempt``) is followed by its REQUEST, the receiver's
  ACKNOWLEDGE and the sender's CONFIRM, each drawn against the IR geometry in the order of the
  batch engine. After a mating the node announces END and waits until both learners say they
  began the next trial (``<ns>/learner/trial``), then places the robots again. With the same
  seed the trial results are those of the batch engine (vision='rendered'). Images of a step
  are sent again after ``retransmit_after`` s of wall time without an answer; a robot silent
  for ``robot_timeout`` s is taken as stopped for that step (counted).
* ``realtime``: the wall clock. The world moves every 200 ms with the latest wheel command of
  each robot; each robot's camera fires on its own 200 ms timer (phase shifted by
  ``camera_phase``), as on the asynchronous hardware; IR frames are relayed as they arrive.

    ros2 run cr_sim simulator --ros-args -p seed:=1 -p trials:=300
"""
from __future__ import annotations

import math
import sys
import time
from collections import deque

import numpy as np

from cr_interfaces.msg import Decision, IrFrame, TrialEvent, WheelVelocities
from cr_interfaces.srv import ResetTrial
from rcl_interfaces.msg import ParameterDescriptor
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import Image
from std_msgs.msg import Header

from cr_ir_link.geometry import HARDWARE_PROFILE, SIMULATION_PROFILE
from cr_sim.camera import CameraConfig
from cr_sim.mating_task import RECEIVER, SENDER, STEP_SECONDS, MatingTask, TaskConfig
from cr_sim.world import WorldConfig
from cr_common.node import (LATCHED, STEP_QUEUE, GraphNode, ParameterError, float_param,
                                   int_param, ns_stamp, param, run, stamp_ns)

#: /trial_event: reliable, volatile, deep enough that no observer misses an event.
EVENT_QUEUE = 1000
STEP_NS = int(round(STEP_SECONDS * 1e9))
MODES = ('lockstep', 'realtime')
IR_PROFILES = {'simulation': SIMULATION_PROFILE, 'hardware': HARDWARE_PROFILE}


class StepExchange:
    """What the lockstep simulator collects for one step before it may advance."""

    def __init__(self, stamp_ns: int):
        self.stamp_ns = stamp_ns
        self.decisions = [None, None]
        self.commands = [None, None]
        self.ir = None          # None: no attempt; else [forward, backward] as drawn so far
        self.ir_phase = None    # 'request', 'acknowledge', 'confirm', 'done'
        self.frames = []        # IR frames stamped with this step, not yet taken
        self.mated = False
        self.published_wall = 0.0

    def complete(self) -> bool:
        if any(d is None for d in self.decisions) or any(c is None for c in self.commands):
            return False
        return not self.decisions[SENDER].attempt or self.ir_phase == 'done'


class SimulatorNode(GraphNode):

    def __init__(self):
        super().__init__('simulator')
        self.mode = param(self, 'mode', 'lockstep', 'how time advances', MODES)
        seed = int_param(self, 'seed', 0, 0, 2**62, 'experiment seed (world stream 0)')
        self.trials = int_param(self, 'trials', 0, 0, 10**9,
                                'trials to run, then exit 0 (0 = run until shut down)')
        robots = param(self, 'robots', ['/cr1', '/cr2'], 'namespaces: sender, receiver')
        if len(robots) != 2 or len(set(robots)) != 2:
            raise ParameterError(f"parameter 'robots' must name two namespaces, got {robots}")
        vision = param(self, 'vision', 'rendered', 'images are rendered', ('rendered',))
        max_steps = int_param(self, 'max_steps_per_trial', 5000, 1, 10**9,
                              'control steps before a trial is ended as truncated')
        profile = param(self, 'ir_profile', 'simulation', 'IR channel model',
                        tuple(IR_PROFILES))
        placement = param(self, 'placement', 'uniform', 'placement between trials',
                          ('uniform', 'random_moves'))
        noise = float_param(self, 'image_noise', 0.0, 0.0, 255.0, 'std of Gaussian image noise')
        loss = float_param(self, 'vision_loss', 0.0, 0.0, 1.0, 'probability of a blank frame')
        self.retransmit_after = float_param(self, 'retransmit_after', 0.5, 0.01, 60.0,
                                            's of wall time before a step is sent again')
        self.robot_timeout = float_param(self, 'robot_timeout', 5.0, 0.05, 600.0,
                                         's of wall time before a silent robot is stopped')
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
        self.camera_phase = float_param(self, 'camera_phase', 0.1, 0.0, 0.2,
                                        's, realtime: receiver camera lag behind the sender')
        self.task = MatingTask(seed, TaskConfig(
            vision=vision, max_steps_per_trial=max_steps, ir_profile=IR_PROFILES[profile],
            face_visits=False,
            world=WorldConfig(placement=placement),
            camera=CameraConfig(noise_std=noise, loss_probability=loss)))

        self.ns = [r.rstrip('/') for r in robots]
        self.frames = [f'{n.strip("/")}/camera' for n in self.ns]
        self.counters = {'steps': 0, 'trials': 0, 'retransmits': 0, 'robot_timeouts': 0,
                         'ir_timeouts': 0,
                         'ir_relayed': 0, 'ir_dropped': 0, 'stale': 0, 'rejected_command': 0}
        self.wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.image_pubs = [self.create_publisher(Image, f'{n}/camera/image_raw', STEP_QUEUE)
                           for n in self.ns]
        self.pose_pubs = [self.create_publisher(PoseStamped, f'{n}/pose', STEP_QUEUE)
                          for n in self.ns]
        self.rx_pubs = [self.create_publisher(IrFrame, f'{n}/ir/rx', STEP_QUEUE) for n in self.ns]
        self.event_pub = self.create_publisher(TrialEvent, '/trial_event', EVENT_QUEUE)
        self.clock_pub = (self.create_publisher(ClockMsg, '/clock', STEP_QUEUE)
                          if self.mode == 'lockstep' else None)
        self.ready_for = [-1, -1]
        for i, n in enumerate(self.ns):
            self.create_subscription(WheelVelocities, f'{n}/wheels/cmd',
                                     lambda m, i=i: self.on_command(i, m), STEP_QUEUE)
            self.create_subscription(Decision, f'{n}/learner/decision',
                                     lambda m, i=i: self.on_decision(i, m), STEP_QUEUE)
            self.create_subscription(IrFrame, f'{n}/ir/tx',
                                     lambda m, i=i: self.on_ir_frame(i, m), STEP_QUEUE)
            self.create_subscription(TrialEvent, f'{n}/learner/trial',
                                     lambda m, i=i: self.on_learner_trial(i, m), LATCHED)
        self.create_service(ResetTrial, '~/reset_trial', self.on_reset_trial)

        self.step_ns = 0
        self.exchange = None       # lockstep: the step being collected
        self.phase = 'starting'    # starting -> running <-> between_trials -> finished
        self.done = False
        self.exit_code = 0
        self.latest_commands = [(0.0, 0.0), (0.0, 0.0)]
        self.timing = [CommandTiming(), CommandTiming()]
        self.create_timer(0.05, self.on_tick, clock=self.wall)
        if self.mode == 'realtime':
            self.create_timer(STEP_SECONDS, self.on_realtime_world, clock=self.wall)
            self.camera_timers = [None, None]
        self.started_wall = time.monotonic()

    # -- start-up: wait until both robots' nodes are there -----------------------------------
    def graph_ready(self) -> bool:
        if any(not self.recorder_subscribes(t) for t in self.recorded_topics):
            return False
        for n in self.ns:
            # vision, wheels, ir_link and learner of each robot: every link of a control step
            # (a frame lost to a link not yet up would make an IR exchange fail in the graph
            # that succeeds in the batch engine)
            if (self.count_subscribers(f'{n}/camera/image_raw')
                    < 1 + self.recorded(f'{n}/camera/image_raw')
                    or self.count_publishers(f'{n}/wheels/cmd') < 1
                    or self.count_publishers(f'{n}/learner/decision') < 1
                    or self.count_subscribers(f'{n}/learner/decision')
                    < 3 + self.recorded(f'{n}/learner/decision')    # wheels, ir_link, us
                    or self.count_publishers(f'{n}/ir/tx') < 1
                    or self.count_subscribers(f'{n}/ir/rx') < 1 + self.recorded(f'{n}/ir/rx')
                    or self.count_subscribers(f'{n}/mating_result') < 1):
                return False
        if (self.count_subscribers('/trial_event')
                < self.event_subscribers + self.recorded('/trial_event')):
            return False
        return all(r >= 0 for r in self.ready_for)

    def recorded(self, topic: str) -> int:
        """1 if the recorder subscribes to ``topic`` (it then counts among its subscribers)."""
        return int(topic in self.recorded_topics)

    def recorder_subscribes(self, topic: str) -> bool:
        return any(f'{e.node_namespace.rstrip("/")}/{e.node_name}' == self.recorder
                   for e in self.get_subscriptions_info_by_topic(topic))

    def on_tick(self) -> None:
        """Wall-clock housekeeping: start, retransmissions, silent robots, realtime cameras."""
        if self.phase == 'starting':
            if self.graph_ready():
                self.get_logger().info(f'graph ready after {time.monotonic() - self.started_wall:.1f} s; '
                                       f'{self.mode} mode, {self.trials or "unlimited"} trials')
                self.begin_trial(first=True)
            return
        if self.phase == 'between_trials':
            self.maybe_begin_next_trial()
            return
        if self.mode != 'lockstep' or self.exchange is None or self.phase != 'running':
            return
        waited = time.monotonic() - self.exchange.published_wall
        if waited > self.robot_timeout:
            for i in (SENDER, RECEIVER):
                if self.exchange.decisions[i] is None or self.exchange.commands[i] is None:
                    self.counters['robot_timeouts'] += 1
                    self.get_logger().warn(f'{self.ns[i]} silent for {waited:.1f} s: stopped '
                                           'for this step')
                    self.exchange.decisions[i] = self.exchange.decisions[i] or _STOPPED
                    self.exchange.commands[i] = self.exchange.commands[i] or (0.0, 0.0)
            if self.exchange.decisions[SENDER].attempt and self.exchange.ir_phase != 'done':
                self.counters['ir_timeouts'] += 1
                self.get_logger().warn(f'IR exchange stuck at {self.exchange.ir_phase} for '
                                       f'{waited:.1f} s: no mating at this step')
                self.exchange.ir_phase = 'done'
            self.maybe_advance()
        elif waited > self.retransmit_after * (1 + self.exchange_retransmits):
            self.exchange_retransmits += 1
            self.counters['retransmits'] += 1
            self.publish_views(missing_only=True)

    # -- trials ------------------------------------------------------------------------------
    def begin_trial(self, first: bool = False) -> None:
        if not first:
            self.task.begin_trial()
        self.event_pub.publish(TrialEvent(header=self.header(), kind=TrialEvent.START,
                                          trial=self.task.trial))
        self.phase = 'running'
        if self.mode == 'lockstep':
            self.start_step()
        else:
            self.start_cameras()

    def end_trial(self, record) -> None:
        self.counters['trials'] += 1
        self.event_pub.publish(TrialEvent(
            header=self.header(), kind=TrialEvent.END, trial=record.trial, steps=record.steps,
            reward=[float(r) for r in record.reward], actions=[int(a) for a in record.actions],
            learning_time=[float(t) for t in record.learning_time], truncated=record.truncated))
        text = (f'trial {record.trial}: {"mated" if record.mated else "truncated"} after '
                f'{record.steps} steps, reward {record.reward[0]:+.0f}/{record.reward[1]:+.0f}')
        if record.trial < 3:   # rclpy: one set of logging filters per call site
            self.get_logger().info(text)
        else:
            self.get_logger().info(text, throttle_duration_sec=5.0)
        self.phase = 'between_trials'
        self.ended_trial = record.trial
        self.between_since = time.monotonic()
        if self.mode == 'realtime':
            self.stop_cameras()
        self.maybe_begin_next_trial()

    def maybe_begin_next_trial(self) -> None:
        if self.trials and self.ended_trial + 1 >= self.trials:
            self.phase = 'finished'
            self.publish_diagnostics()
            self.get_logger().info(f'{self.trials} trials done')
            self.done = True
            return
        waited = time.monotonic() - self.between_since
        if all(r > self.ended_trial for r in self.ready_for) or waited > self.robot_timeout:
            if waited > self.robot_timeout:
                self.counters['robot_timeouts'] += 1
            self.begin_trial()

    def on_learner_trial(self, i: int, msg: TrialEvent) -> None:
        if msg.kind == TrialEvent.START:
            self.ready_for[i] = max(self.ready_for[i], msg.trial)
            if self.phase == 'between_trials':
                self.maybe_begin_next_trial()

    def on_reset_trial(self, request, response):
        if self.phase != 'running':
            response.success, response.message = False, f'no trial running ({self.phase})'
            return response
        self.get_logger().info(f'reset_trial: {request.reason}')
        record = self.task.finish_trial(mated=False, truncated=True)
        self.exchange = None
        self.end_trial(record)
        response.success, response.trial = True, self.task.trial + 1
        response.message = f'trial {record.trial} aborted'
        return response

    # -- lockstep ------------------------------------------------------------------------------
    def start_step(self) -> None:
        self.exchange = StepExchange(self.step_ns)
        self.exchange_retransmits = 0
        self.clock_pub.publish(ClockMsg(clock=ns_stamp(self.step_ns)))
        self.images = self.task.render_images()
        self.publish_views()

    def publish_views(self, missing_only: bool = False, robots=(SENDER, RECEIVER)) -> None:
        stamp = ns_stamp(self.step_ns)
        poses = self.task.poses
        for i in robots:
            if missing_only and self.exchange.decisions[i] is not None \
                    and self.exchange.commands[i] is not None:
                continue
            image = self.images[i]
            h, w = image.shape[:2]
            msg = Image(height=h, width=w, encoding='rgb8', is_bigendian=0, step=3 * w)
            msg.header.stamp = stamp
            msg.header.frame_id = self.frames[i]
            msg.data = image.tobytes()
            self.image_pubs[i].publish(msg)
            self.pose_pubs[i].publish(pose_msg(poses[i], stamp))
        if self.exchange is not None:
            self.exchange.published_wall = self.exchange.published_wall or time.monotonic()

    def exchange_of(self, msg):
        """Lockstep: the step being collected, if ``msg`` belongs to it (else counted stale)."""
        ex = self.exchange
        if ex is None or self.phase != 'running':
            return None
        if stamp_ns(msg.header.stamp) != ex.stamp_ns:
            self.counters['stale'] += 1
            return None
        return ex

    def on_decision(self, i: int, msg: Decision) -> None:
        if self.mode == 'realtime':
            if self.phase == 'running':
                self.task.count(i, msg)     # the trial's bookkeeping, as the decisions come
            return
        ex = self.exchange_of(msg)
        if ex is not None and ex.decisions[i] is None:
            ex.decisions[i] = msg
            if i == SENDER:
                if msg.attempt:
                    ex.ir, ex.ir_phase = [None, None], 'request'
                self.settle_ir()
            self.maybe_advance()

    def on_command(self, i: int, msg: WheelVelocities) -> None:
        v = (msg.right, msg.left)
        if not all(math.isfinite(x) for x in v):
            self.counters['rejected_command'] += 1
            return
        if msg.watchdog:
            # the robot's brain is silent. Lockstep waits for the step's own command (a silent
            # robot is stopped after robot_timeout); realtime applies the stop.
            if self.mode == 'realtime':
                self.latest_commands[i] = (0.0, 0.0)
            return
        self.latest_commands[i] = v
        if self.mode == 'realtime':
            self.timing[i].command(self.get_clock().now().nanoseconds, stamp_ns(msg.header.stamp))
            return
        ex = self.exchange_of(msg)
        if ex is not None and ex.commands[i] is None:
            ex.commands[i] = v
            self.maybe_advance()

    def maybe_advance(self) -> None:
        ex = self.exchange
        if ex is None or not ex.complete():
            return
        self.exchange = None
        ir = tuple(ex.ir) if ex.ir is not None else None
        outcome = self.task.apply(ex.decisions, wheels=ex.commands, ir=ir)
        self.counters['steps'] += 1
        self.step_ns += STEP_NS
        if outcome.trial_over:
            self.end_trial(outcome.record)
        else:
            self.start_step()

    # -- the IR channel --------------------------------------------------------------------------
    def on_ir_frame(self, i: int, msg: IrFrame) -> None:
        """A frame emitted by robot i: relay it to the partner when the IR geometry allows."""
        partner = 1 - i
        ex = self.exchange
        if self.mode == 'lockstep' and ex is not None and stamp_ns(msg.header.stamp) == ex.stamp_ns:
            # a frame of this step's exchange; it may come before the sender's decision does
            ex.frames.append((i, msg))
            self.settle_ir()
            return
        if self.mode == 'realtime' and self.phase == 'running':
            # as it arrives: REQUEST and ACKNOWLEDGE are drawn against the channel model, a
            # CONFIRM that gets through ends the trial in a mating
            if msg.kind in (IrFrame.REQUEST, IrFrame.ACKNOWLEDGE):
                self.relay(i, partner, msg, self.task.transmit(i, partner))
            else:
                passed = self.task.in_cone(i, partner)
                self.relay(i, partner, msg, passed)
                if passed and i == SENDER and msg.kind == IrFrame.CONFIRM:
                    self.end_trial(self.task.finish_trial(mated=True))
            return
        # a frame that is not part of the step's exchange (e.g. a forged one): geometry only
        self.relay(i, partner, msg, self.task.in_cone(i, partner))

    def settle_ir(self) -> None:
        """Lockstep: take the step's frames in the handshake's order, drawing each direction
        against the IR channel in the batch engine's order (forward, then backward)."""
        ex = self.exchange
        if ex is None or ex.decisions[SENDER] is None:
            return                      # the frames wait for the sender's decision
        expected = {'request': (SENDER, IrFrame.REQUEST),
                    'acknowledge': (RECEIVER, IrFrame.ACKNOWLEDGE),
                    'confirm': (SENDER, IrFrame.CONFIRM)}
        progressed = True
        while progressed and ex.frames:
            progressed = False
            for k, (i, msg) in enumerate(ex.frames):
                if expected.get(ex.ir_phase) != (i, msg.kind):
                    continue
                del ex.frames[k]
                if ex.ir_phase == 'request':
                    ex.ir[0] = passed = self.task.transmit(SENDER, RECEIVER)
                    ex.ir_phase = 'acknowledge' if passed else 'done'
                elif ex.ir_phase == 'acknowledge':
                    ex.ir[1] = passed = self.task.transmit(RECEIVER, SENDER)
                    ex.ir_phase = 'confirm' if passed else 'done'
                else:
                    passed = True   # the sender -> receiver direction passed at this step
                    ex.ir_phase = 'done'
                self.relay(i, 1 - i, msg, passed)
                progressed = True
                break
        if ex.ir_phase in (None, 'done'):
            # frames outside the handshake (no attempt, or after it settled): geometry only
            for i, msg in ex.frames:
                self.relay(i, 1 - i, msg, self.task.in_cone(i, 1 - i))
            ex.frames.clear()
        self.maybe_advance()

    def relay(self, i: int, partner: int, msg: IrFrame, passed: bool) -> None:
        if passed:
            self.counters['ir_relayed'] += 1
            self.rx_pubs[partner].publish(msg)
        else:
            self.counters['ir_dropped'] += 1

    # -- realtime ---------------------------------------------------------------------------
    def start_cameras(self) -> None:
        self.stop_cameras()
        self.camera_timers[SENDER] = self.create_timer(
            STEP_SECONDS, lambda: self.realtime_view(SENDER), clock=self.wall)
        self.camera_timers[RECEIVER] = self.create_timer(
            STEP_SECONDS, lambda: self.realtime_view(RECEIVER), clock=self.wall, autostart=False)
        self.create_oneshot(self.camera_phase, self.camera_timers[RECEIVER].reset, self.wall)

    def stop_cameras(self) -> None:
        for k, timer in enumerate(self.camera_timers):
            if timer is not None:
                timer.cancel()
                self.destroy_timer(timer)
                self.camera_timers[k] = None

    def realtime_view(self, i: int) -> None:
        self.step_ns = self.get_clock().now().nanoseconds
        self.images = [None, None]
        self.images[i] = self.task.render_image(i)
        self.publish_views(robots=(i,))

    def on_realtime_world(self) -> None:
        """Realtime: move the world one 200 ms step with the latest wheel commands."""
        if self.phase != 'running':
            return
        self.counters['steps'] += 1
        if self.task.advance_world(self.latest_commands):
            self.end_trial(self.task.finish_trial(mated=False, truncated=True))

    # -- housekeeping -----------------------------------------------------------------------
    def header(self):
        return Header(stamp=ns_stamp(self.step_ns) if self.mode == 'lockstep'
                      else self.get_clock().now().to_msg())

    def diagnostic_values(self) -> dict:
        values = dict(self.counters)
        if self.mode == 'realtime':
            for i, timing in enumerate(self.timing):
                values.update({f'{self.ns[i].strip("/")}_{k}': v
                               for k, v in timing.summary().items()})
        return values

    def on_shutdown(self) -> None:
        """Before the process ends, wait (bounded) until every subscriber acknowledged the
        last trial events (the recorder too); then the final counters."""
        self.event_pub.wait_for_all_acked(Duration(seconds=5.0))
        super().on_shutdown()


class CommandTiming:
    """Realtime: how long a camera frame takes to become a wheel command, and how regular the
    commands are (the 200 ms control period of a robot as the world sees it)."""

    def __init__(self, keep: int = 20000):
        self.latency_ns = deque(maxlen=keep)
        self.period_ns = deque(maxlen=keep)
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


class _Stopped:
    """The decision of a robot that did not answer: stop, not learning, no attempt."""
    action, attempt, learning, searching, reward = 0, False, False, False, 0.0


_STOPPED = _Stopped()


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
