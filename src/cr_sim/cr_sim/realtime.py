"""Realtime: asynchronous robots on the graph's clock; the timekeeper of cr_sim.sim_node.

The simulator's ``realtime`` mode: the graph's clock, which the simulator publishes at
``real_time_factor`` x the wall's pace. Each robot's camera fires on its own 200 ms timer
(the receiver ``control.receiver_phase`` behind), as on the asynchronous hardware: 200 ms / k
of the wall's steady clock, since this node makes the graph's clock (its own /clock would
reach it late, and in ``clock_step`` steps: a camera timer on it fired its second frame of a
run 16 ms after the first, and every frame up to 5 ms late); the world
moves continuously with the latest wheel command of each robot (it is advanced to the
present at every event, up to ``MAX_ADVANCE`` s at once: a longer jump of the clock moves
nothing and is counted as ``clock_jumps``); IR frames are relayed as they arrive.
"""
from __future__ import annotations

import collections
import time
from typing import TYPE_CHECKING

from cr_common.node import float_param, ns_stamp, stamp_ns, STEP_QUEUE
from cr_common.robots import REAL_TIME_FACTORS, RECEIVER, SENDER, STEP_SECONDS
from cr_common.validate import validate_stamp
from cr_interfaces.msg import IrFrame, IrStatus
from geometry_msgs.msg import TwistStamped
import numpy as np
from rosgraph_msgs.msg import Clock as ClockMsg

if TYPE_CHECKING:
    from cr_sim.sim_node import SimulatorNode

#: frames of a robot whose stamps a command is matched with (its decision is 240 ms, about
#: one frame, behind at most in the hardware profile)
FRAMES_TIMED = 16
#: s of sim time the realtime world is moved at once at most (a longer jump of the clock is
#: not driven: World.step's own bound).
MAX_ADVANCE = 60.0


class Realtime:
    """The graph's clock; asynchronous cameras; the world advanced at every event.

    The simulator publishes ``/clock`` itself, ``real_time_factor`` times faster than the wall
    (as Gazebo's real-time factor), in steps of ``clock_step`` seconds of sim time; every node of
    the graph runs with ``use_sim_time``, so every timer, delay and timeout of the graph (the
    computational delay, the IR timeout, the wheels' watchdog) runs on that clock; the
    cameras run on the wall at its pace (module doc).
    """

    def __init__(self, node: 'SimulatorNode'):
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
        #: the stamps of each robot's latest frames: a command stamped with one is that
        #: frame's (a control period); any other (the wheels' watchdog stop) is not timed
        self.frame_stamps = [collections.deque(maxlen=FRAMES_TIMED),
                             collections.deque(maxlen=FRAMES_TIMED)]
        self.cameras = [None, None]
        self.trials = 0
        self.running = False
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
                self.node.drive(self.latest, dt)
            else:                  # not a time the world can have moved through
                self.node.counters['clock_jumps'] += 1
        self.last_ns = now

    def start_trial(self) -> None:
        node = self.node
        self.latest = [(0.0, 0.0), (0.0, 0.0)]
        self.last_ns = self.trial_start_ns = self.now_ns()
        for timing in self.timing:
            timing.new_trial(self.trial_start_ns)
        self.trials += 1
        if self.cameras[SENDER] is None:    # made once: a destroyed timer is never freed
            # on the wall, at the graph's clock's pace: this node makes that clock, and its
            # own /clock reaches it late and in clock_step steps
            self.cameras = [node.create_timer(STEP_SECONDS / self.factor,
                                              lambda i=i: self.view(i), clock=node.wall,
                                              autostart=False) for i in (SENDER, RECEIVER)]
        self.cameras[SENDER].reset()

        def first_receiver_frame(trial=self.trials):   # the receiver's cycle, camera_phase behind
            if self.trials == trial and self.running:
                self.cameras[RECEIVER].reset()
                self.view(RECEIVER)
        self.running = True
        node.create_oneshot(node.camera_phase / self.factor, first_receiver_frame,
                            clock=node.wall)
        self.view(SENDER)

    def resend_clock(self) -> None:
        """Nothing: the realtime /clock never stops."""

    def stop_trial(self) -> None:
        self.running = False
        for timer in self.cameras:
            if timer is not None:
                timer.cancel()

    def view(self, i: int) -> None:
        node = self.node
        if node.phase != 'running':
            return
        self.advance()
        if i == SENDER and node.sim.at_step_cap:
            node.end_trial(truncated=True)
            return
        stamp = self.stamp()
        self.frame_stamps[i].append(stamp_ns(stamp))
        node.publish_view(i, stamp)
        node.sim.frame_taken(i)
        if i == SENDER:
            node.counters['steps'] += 1

    def on_command(self, i: int, msg: TwistStamped, info=None) -> None:
        """The robot's wheels from now on; a watchdog stop (a zero twist, when its brain is
        silent) is a command as any other. ``info``: the message's, its source timestamp
        (when the wheels published it, wall time) for the last hop of the timing.
        """
        node = self.node
        v = node.valid_command(i, msg)
        if v is None:
            return
        why = validate_stamp(msg.header.stamp, self.now_ns(), node.future_tolerance)
        if why is not None:
            node.reject(why, f'{node.ns[i]} velocity command stamped '
                             f'{stamp_ns(msg.header.stamp)} ns, clock {self.now_ns()} ns')
            return
        stamp = stamp_ns(msg.header.stamp)
        if node.phase == 'running' and stamp >= self.trial_start_ns:
            if stamp in self.frame_stamps[i]:
                # a control period of this trial, not a pause between two
                sent = (info or {}).get('source_timestamp')
                self.timing[i].command(self.now_ns(), stamp,
                                       None if not sent else time.time_ns() - sent)
            else:        # the wheels' own (their watchdog's stop): no frame's command
                self.timing[i].others += 1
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


class Samples:
    """The last ``keep`` integer samples, in a ring of one array (a summary of them costs no
    conversion of Python objects: the realtime diagnostics, every second, in the simulator's
    thread).
    """

    def __init__(self, keep: int):
        self.ring = np.zeros(keep, dtype=np.int64)
        self.count = 0

    def append(self, value: int) -> None:
        self.ring[self.count % len(self.ring)] = value
        self.count += 1

    def __len__(self) -> int:
        return min(self.count, len(self.ring))

    def values(self) -> np.ndarray:
        return self.ring[:len(self)]


class CommandTiming:
    """Realtime: how long a camera frame takes to become a wheel command, and how regular the
    commands are (the 200 ms control period of a robot as the world sees it). Only commands
    stamped with one of the robot's frames are timed: the wheels' watchdog stop (stamped when
    it fires, after 1 s without a decision: at a trial's start, its first decision 370 ms in,
    it once made a 5 ms "period") is counted as ``others``.
    """

    #: periods kept in ``worst``, the farthest from 200 ms
    WORST = 3

    def __init__(self, keep: int = 20000):
        self.latency_ns = Samples(keep)
        self.period_ns = Samples(keep)
        #: wall ns from the command's publication (its source timestamp) to its use here
        self.apply_ns = Samples(keep)
        self.last_ns = None
        self.trial_start_ns = 0
        #: commands stamped with no frame of the robot (the wheels' watchdog stops): applied,
        #: not timed
        self.others = 0
        #: the periods farthest from 200 ms, with when they ended: (|period - 200 ms| ns,
        #: period ns, sim ns, ns since the trial's start, latency ns), worst first
        self.worst: list[tuple] = []

    def new_trial(self, start_ns: int = 0) -> None:
        """The pause between two trials is not a control period."""
        self.last_ns = None
        self.trial_start_ns = start_ns

    def command(self, now_ns: int, stamp_ns: int, apply_ns=None) -> None:
        self.latency_ns.append(now_ns - stamp_ns)
        if apply_ns is not None:
            self.apply_ns.append(apply_ns)
        if self.last_ns is not None:
            period = now_ns - self.last_ns
            self.period_ns.append(period)
            off = abs(period - 200_000_000)
            if len(self.worst) < self.WORST or off > self.worst[-1][0]:
                self.worst = sorted(self.worst + [(off, period, now_ns, now_ns -
                                                   self.trial_start_ns, now_ns - stamp_ns)],
                                    reverse=True)[:self.WORST]
        self.last_ns = now_ns

    def summary(self) -> dict:
        if len(self.period_ns) < 2:
            return {}
        lat = np.percentile(self.latency_ns.values(), (50, 99)) / 1e6
        per = self.period_ns.values() / 1e6
        out = {'latency_p50_ms': round(float(lat[0]), 3),
               'latency_p99_ms': round(float(lat[1]), 3),
               'period_mean_ms': round(float(per.mean()), 3),
               'period_jitter_p99_ms': round(float(np.percentile(np.abs(per - 200.0), 99)), 3)}
        if len(self.apply_ns):
            apply = np.percentile(self.apply_ns.values(), (50, 99)) / 1e6
            out.update(apply_p50_ms=round(float(apply[0]), 3),
                       apply_p99_ms=round(float(apply[1]), 3))
        out['commands'] = self.latency_ns.count
        out['commands_of_no_frame'] = self.others
        # where the jitter's tail is: [sim s, period ms, ms since the trial's start, latency ms]
        out['worst_periods'] = str([[round(t / 1e9, 3), round(p / 1e6, 1), round(a / 1e6, 1),
                                     round(lat / 1e6, 1)] for _, p, t, a, lat in self.worst])
        return out
