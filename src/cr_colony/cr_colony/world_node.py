"""colony_sim: the world of a colony of N Cyber Rodents, stepped in lockstep with its agents.

The world is ``cr_evolution.world.ColonyWorld`` (the array engine's own stages: what each
robot sees; matings; drive, energy, captures, deaths and births); each robot, in its own
namespace (/cr1 ... /crN), has the nodes of a robot: ``vision`` (its camera image -> what it
sees), its learner ``colony_agent``, ``wheels`` and ``colony_ir_link``. Per robot::

    camera/image_raw sensor_msgs/Image rgb8        what its camera sees, one per step
                                                   (cr_sim.colony_camera)
    camera/camera_info sensor_msgs/CameraInfo      its camera model, with each image
    colony/view      cr_interfaces/ColonyView      the step, its agent, its energy, the events
                                                   before it (and the world's own look, for
                                                   the record)
    battery_state    sensor_msgs/BatteryState      its battery (percentage = energy, 0..1;
                                                   present = a live agent in it)
    colony/decision  cr_interfaces/ColonyDecision  <- its agent's answer: attempt, behaviour
    cmd_vel          geometry_msgs/TwistStamped    <- its wheels' command of the step, which
                                                   drives it
    colony/event     cr_interfaces/ColonyEvent     mated, captured, born (with the genome), in
                                                   order; reliable, transient local: an agent
                                                   that joins late gets every one
    ir/tx, ir/rx     cr_interfaces/IrFrame         <- -> the IR channel of a mating's partners
    colony/genome    cr_interfaces/ColonyGenome    <- the genome a partner received over IR

and for the colony ``/colony/markers`` (visualization_msgs/MarkerArray in ``map``, every
``markers_period`` s of wall time: arena, robots coloured by their batteries, packs, and a
line between the partners of each recent mating; cr_colony.markers), ``/colony/population``
(cr_interfaces/Population, latched with history: when a report window closes, every
``evolution.report_steps`` steps, with the window's row of the array engine's report, and at
the end) and ``/clock`` (the step's time, 0.2 s a
step). A step is sent when every live robot has answered the last one, its decision and its
wheel command both; a view (and its image) not answered within ``retransmit_after`` s is sent
again (then 2, 3 ... times as late, at most 5 s), and the answers to repeats are taken once
(an answer to an older step is counted as ``stale``). A decision for a step not sent yet,
naming another agent than the robot's, or holding an action or behaviour out of range, is
refused and counted (``rejected_<why>``, cr_colony.inbox.Barrier); so is a cmd_vel not
finite or beyond the wheels' speed (``command``), of another frame than the robot's
``base_link`` (``frame``), or stamped off a step (``stamp``).

A mating's genomes cross over IR (cr_colony.genes_ir): the matings of a step are found one at
a time, in robot order (``ColonyWorld.next_mating``); the node tells both partners (MATED,
the initiator marked), relays their handshake's frames between the two of them (frames of
anyone else, or while no mating is open, are dropped and counted as ``ir_dropped``) and
waits for both reports of what they received; the offspring is made from those genomes
(``ColonyWorld.mate``: a refused one is counted, as the array engine counts a corrupt one),
then the next mating is found. A report of another step, robot, agent or partner, or with a
genome out of its ranges, is refused and counted (``rejected_genome_report``); without both
reports after ``retransmit_after`` s each partner gets its last frame again.
After ``steps`` steps the node writes the world's arrays and its counters to ``state_file``
(npz) and ends: the agents' decisions were the array engine's for the same seed and colony,
so these arrays are the engine's too.

    ros2 run cr_colony colony_sim --ros-args -p steps:=2000 -p sets:="['colony.robots=4']"
"""
from __future__ import annotations

import json
import os
import time

from cr_common.diff_drive import wheels_from_twist
from cr_common.node import (EVENT_HISTORY, float_param, GraphNode, int_param, LATCHED,
                            LATCHED_HISTORY, ns_stamp, param, ParameterError, run, stamp_ns,
                            STEP_QUEUE)
from cr_common.robots import REAL_TIME_FACTORS, STEP_NS
from cr_common.validate import validate_frame, validate_twist
from cr_evolution import engine
from cr_evolution.genome import GENE_NAMES
from cr_evolution.world import ColonyWorld
from cr_interfaces.msg import (ColonyDecision, ColonyEvent, ColonyGenome, ColonyView, IrFrame,
                               Population)
from cr_sim.colony_camera import new_image, render_view
from cr_sim.startup import RECORDER_SETTLE
from cr_sim.views import camera_info_msg, robot_frames, stamped_info, wanted
from geometry_msgs.msg import TwistStamped
import numpy as np
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import BatteryState, CameraInfo, Image
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from .exchange import Exchanges
from .inbox import Barrier
from .markers import colony_markers, MatingLog
from .params import colony_configuration, namespaces, vision_parameters

#: The world's arrays the state file holds.
STATE_ARRAYS = ('poses', 'commands', 'batteries', 'placements', 'RI', 'CI', 'CF', 'genomes',
                'reports')
RETRANSMIT_MAX = 5.0
#: The columns of a report row (ColonyBatch.rows).
REPORT_COLUMNS = [*engine.REPORT_NAMES, *(f'{g}_mean' for g in GENE_NAMES),
                  *(f'{g}_sd' for g in GENE_NAMES)]


class ColonySimNode(GraphNode):

    def __init__(self, **kwargs):
        super().__init__('colony_sim', **kwargs)
        config, seed, colony = colony_configuration(self)
        try:
            vision_parameters(config)            # the robots see through their cameras
        except ValueError as err:
            raise ParameterError(str(err)) from None
        self.wheel_base = float(config['world.wheel_base'])
        self.max_speed = float(config['world.max_wheel_speed'])
        self.steps = int_param(self, 'steps', 2000, 1, 10 ** 9,
                               'control steps to run, then the node ends')
        self.retransmit_after = float_param(self, 'retransmit_after', 0.5, 0.01, 60.0,
                                            's without every answer before a view is resent')
        mode = param(self, 'mode', 'lockstep', 'lockstep (each step waits for every agent) or '
                     'realtime (a step every 0.2 s / real_time_factor of wall time)',
                     ('lockstep', 'realtime'))
        self.realtime = mode == 'realtime'
        factor = float_param(self, 'real_time_factor', 1.0, *REAL_TIME_FACTORS,
                             "realtime: sim seconds per wall second of the colony's clock")
        self.state_file = param(self, 'state_file', '',
                                "npz the world's arrays are written to at the end ('' = none)")
        self.recorder = param(self, 'recorder', '',
                              "the recorder's node (fully qualified) to wait for ('' = none)")
        markers_period = float_param(self, 'markers_period', 0.2, 0.0, 60.0,
                                     's of wall time between /colony/markers (0 = none)')
        self.recorded_topics = [t for t in param(self, 'recorded_topics', [''],
                                                 'topics the recorder must subscribe first')
                                if t]
        self.world = ColonyWorld(config, seed, colony, self.steps)
        self.robots = namespaces(self.world.n_robots)
        self.counters.update(steps=0, retransmits=0, stale=0, matings=0, births=0,
                             captures=0, ir_relayed=0, ir_dropped=0, ir_retransmits=0,
                             genome_reports_ignored=0, exchanges_done=0,
                             exchanges_abandoned=0, late=0)
        self.view_pubs, self.battery_pubs, self.event_pubs, self.rx_pubs = [], [], [], []
        self.image_pubs, self.info_pubs, self.infos = [], [], []
        camera = config.task().camera
        self.base_frames = [robot_frames(ns)['base_link'] for ns in self.robots]
        self.camera_frames = [robot_frames(ns)['camera'] for ns in self.robots]
        for i, ns in enumerate(self.robots):
            self.image_pubs.append(self.create_publisher(Image, f'{ns}/camera/image_raw',
                                                         STEP_QUEUE))
            self.info_pubs.append(self.create_publisher(CameraInfo, f'{ns}/camera/camera_info',
                                                        STEP_QUEUE))
            self.infos.append(camera_info_msg(camera, robot_frames(ns)['camera']))
            self.create_subscription(TwistStamped, f'{ns}/cmd_vel',
                                     lambda msg, i=i: self.on_cmd_vel(i, msg), STEP_QUEUE)
            self.view_pubs.append(self.create_publisher(ColonyView, f'{ns}/colony/view',
                                                        STEP_QUEUE))
            self.battery_pubs.append(self.create_publisher(BatteryState, f'{ns}/battery_state',
                                                           STEP_QUEUE))
            self.event_pubs.append(self.create_publisher(ColonyEvent, f'{ns}/colony/event',
                                                         EVENT_HISTORY))
            self.create_subscription(ColonyDecision, f'{ns}/colony/decision',
                                     lambda msg, i=i: self.on_decision(i, msg), STEP_QUEUE)
            self.rx_pubs.append(self.create_publisher(IrFrame, f'{ns}/ir/rx', STEP_QUEUE))
            self.create_subscription(IrFrame, f'{ns}/ir/tx',
                                     lambda msg, i=i: self.on_frame(i, msg), STEP_QUEUE)
            self.create_subscription(ColonyGenome, f'{ns}/colony/genome',
                                     lambda msg, i=i: self.on_genome(i, msg), STEP_QUEUE)
        self.population_pub = self.create_publisher(Population, '/colony/population',
                                                    LATCHED_HISTORY)
        self.clock_pub = self.create_publisher(Clock, '/clock', STEP_QUEUE)
        self.sent = [0] * len(self.robots)       # events sent to each robot
        self.barrier = Barrier(drives=True)
        self.views: dict[int, ColonyView] = {}
        self.images: dict[int, Image] = {}
        self.image, self.boxes = new_image(self.world.batch.camera), np.zeros((3, 4))
        self.stepping = False                   # the barrier is through: stages 4 and 5 run
        self.step_events: list[tuple] = []      # the step's events so far, and how many sent
        self.events_sent = 0
        self.exchanges = Exchanges()            # the matings waiting for their genomes
        self.last_action: dict[int, tuple] = {}   # realtime: each robot's last decision
        self.started = False
        self.ready_since = None
        self.done = False
        self.sent_wall = 0.0
        self.repeats = 0
        self.create_timer(0.01, self.on_tick)
        if self.realtime:
            self.create_timer(STEP_NS / 1e9 / factor, self.on_realtime_step, clock=self.wall)
        self.mating_log = MatingLog()
        if markers_period > 0.0:
            self.marker_pub = self.create_publisher(MarkerArray, '/colony/markers', LATCHED)
            self.create_timer(markers_period, self.publish_markers, clock=self.wall)
        self.get_logger().info(f'colony of {len(self.robots)} robots ({", ".join(self.robots)}),'
                               f' seed {seed}, colony {colony}, {self.steps} steps: waiting '
                               'for every agent')

    # -- start ------------------------------------------------------------------------------
    def graph_ready(self) -> bool:
        """Every robot's agent reads its views and events and publishes its decisions; the
        recorder, when there is one, subscribes to every recorded topic, and has for
        RECORDER_SETTLE s (cr_sim.startup).
        """
        ready = all(p.get_subscription_count() > 0 for pubs in (
            self.view_pubs, self.event_pubs, self.image_pubs) for p in pubs) and all(
            self.count_publishers(f'{ns}/{t}') > 0 for ns in self.robots
            for t in ('colony/decision', 'cmd_vel', 'colony/sight'))
        ready = ready and all(
            any(f'{i.node_namespace.rstrip("/")}/{i.node_name}' == self.recorder
                for i in self.get_subscriptions_info_by_topic(t)) for t in self.recorded_topics)
        if not ready or not self.recorder:
            self.ready_since = None
            return ready
        self.ready_since = self.ready_since or time.monotonic()
        return time.monotonic() - self.ready_since >= RECORDER_SETTLE

    def on_tick(self) -> None:
        if self.done:
            return
        if not self.started:
            if self.graph_ready():
                self.started = True
                self.get_logger().info('every agent is there: the colony starts')
                for robot, agent, genes in self.world.agents_born():
                    self.send_event(robot, engine.EV_BORN, agent, -1, genes)
                self.open_step()
            return
        wait = min(self.retransmit_after * (1 + self.repeats), RETRANSMIT_MAX)
        if self.exchanges.by_robot and time.monotonic() - self.sent_wall > wait:
            self.repeats += 1
            self.counters['ir_retransmits'] += 1
            self.sent_wall = time.monotonic()
            for exchange in self.exchanges.open_exchanges:      # to the other partner again
                for robot, frame in exchange.last_frames.items():
                    if exchange.other(robot) not in exchange.received:
                        self.rx_pubs[exchange.other(robot)].publish(frame)
            return
        if self.barrier.missing and not self.stepping and not self.realtime and \
                time.monotonic() - self.sent_wall > wait:
            self.repeats += 1
            self.counters['retransmits'] += 1
            self.sent_wall = time.monotonic()
            for robot in self.barrier.missing:
                self.image_pubs[robot].publish(self.images[robot])
                self.view_pubs[robot].publish(self.views[robot])

    # -- a step -----------------------------------------------------------------------------
    @property
    def step(self) -> int:
        return int(self.world.batch.CI[0, engine.STEP])

    def stamp(self):
        return ns_stamp(self.step * STEP_NS)

    def open_step(self) -> None:
        """What each robot sees and its battery; the barrier waits for each live agent."""
        while True:
            stamp = self.stamp()
            self.clock_pub.publish(Clock(clock=stamp))
            seen = {robot: (energy, view) for robot, energy, view in self.world.observe()}
            ri = self.world.batch.RI[0]
            rf = self.world.batch.RF[0]
            for i, ns in enumerate(self.robots):
                self.battery_pubs[i].publish(BatteryState(
                    header=Header(stamp=stamp, frame_id=self.base_frames[i]),
                    voltage=float('nan'), current=float('nan'), charge=float('nan'),
                    capacity=float('nan'), design_capacity=float('nan'),
                    temperature=float('nan'), percentage=float(rf[i, engine.ENERGY]),
                    power_supply_status=BatteryState.POWER_SUPPLY_STATUS_DISCHARGING,
                    power_supply_health=(BatteryState.POWER_SUPPLY_HEALTH_GOOD if i in seen
                                         else BatteryState.POWER_SUPPLY_HEALTH_DEAD),
                    power_supply_technology=BatteryState.POWER_SUPPLY_TECHNOLOGY_UNKNOWN,
                    present=i in seen, location=ns))
            self.views, self.images = {}, {}
            for robot, (energy, v) in seen.items():
                self.images[robot] = self.camera_image(robot, v, stamp)
                self.image_pubs[robot].publish(self.images[robot])
                if wanted(self.info_pubs[robot]):
                    self.info_pubs[robot].publish(stamped_info(self.infos[robot], stamp))
                self.views[robot] = ColonyView(
                    header=Header(stamp=stamp, frame_id=self.camera_frames[robot]),
                    step=self.step, agent=int(ri[robot, engine.AGENT]),
                    events=self.sent[robot], energy=energy, robot_seen=int(v[0]),
                    feature=int(v[1]), angle=float(v[2]), size=float(v[3]),
                    battery_seen=int(v[4]), battery_angle=float(v[5]),
                    battery_size=float(v[6]))
                self.view_pubs[robot].publish(self.views[robot])
            self.barrier.begin(self.step, {r: int(ri[r, engine.AGENT]) for r in seen})
            self.sent_wall = time.monotonic()
            self.repeats = 0
            if seen or self.realtime:      # realtime: the next step comes on its timer
                return
            self.world.begin([])           # a colony without a live agent goes on alone
            self.step_events, self.events_sent = [], 0
            if not self.finish_step():
                return

    def camera_image(self, robot: int, seen, stamp) -> Image:
        """What robot ``robot``'s camera sees at this step (cr_sim.colony_camera)."""
        b = self.world.batch
        render_view(b.poses[0], robot, seen, b.batteries[0], b.cp, b.camera, b.seed,
                    int(b.CI[0, engine.COLONY]), self.step, self.boxes, self.image)
        h, w = self.image.shape[:2]
        return Image(header=Header(stamp=stamp, frame_id=self.camera_frames[robot]),
                     height=h, width=w, encoding='rgb8', is_bigendian=0, step=3 * w,
                     data=self.image.tobytes())

    def on_decision(self, robot: int, msg: ColonyDecision) -> None:
        why = self.barrier.offer(robot, int(msg.step), int(msg.agent), int(msg.action),
                                 bool(msg.attempt), int(msg.behaviour))
        if why == 'stale':
            self.counters['stale'] += 1
        elif why is not None:
            self.reject(why, f'{self.robots[robot]}: step {msg.step}, agent {msg.agent}, '
                             f'action {msg.action}, behaviour {msg.behaviour}')
        else:
            self.maybe_step()

    def on_cmd_vel(self, robot: int, msg: TwistStamped) -> None:
        """Robot ``robot``'s wheels' command: its wheel speeds for the step of its stamp."""
        ns = stamp_ns(msg.header.stamp)
        why = (validate_twist(msg, self.max_speed, self.wheel_base)
               or validate_frame(msg.header, self.base_frames[robot])
               or (None if ns % STEP_NS == 0 else 'stamp'))
        if why is None:
            right, left = wheels_from_twist(msg.twist.linear.x, msg.twist.angular.z,
                                            self.wheel_base)
            why = self.barrier.drive(robot, ns // STEP_NS, right, left)
        if why == 'stale':
            self.counters['stale'] += 1
        elif why is not None:
            lin, ang = msg.twist.linear, msg.twist.angular
            self.reject(why, f'{self.robots[robot]} cmd_vel linear ({lin.x}, {lin.y}, {lin.z})'
                             f' angular ({ang.x}, {ang.y}, {ang.z}) of frame '
                             f'{msg.header.frame_id!r}, stamp {ns} ns')
        else:
            self.maybe_step()

    def maybe_step(self) -> None:
        """Lockstep: with every live robot's answer in, the step goes on."""
        if self.barrier.complete and not self.stepping and not self.realtime:
            self.stepping = True
            self.world.begin(self.barrier.decisions(), self.barrier.drives)
            self.step_events, self.events_sent = [], 0
            self.proceed()

    def proceed(self) -> None:
        """Stage 4, mating by mating: in lockstep each waits for its genomes over IR (module
        doc); then stage 5 and the next step.
        """
        while (pair := self.world.next_mating(self.step_events)) is not None:
            ri = self.world.batch.RI[0]
            self.exchanges.begin(self.step, *pair, {r: int(ri[r, engine.AGENT]) for r in pair})
            self.counters['exchanges_abandoned'] = self.exchanges.abandoned
            self.mating_log.add(self.step, *pair)
            self.send_events(initiator=pair[0])
            if not self.realtime:
                self.sent_wall = time.monotonic()
                self.repeats = 0
                return
        self.stepping = False
        if self.finish_step():
            self.open_step()

    def on_realtime_step(self) -> None:
        """Realtime: the step's decisions are those in by now; a robot whose agent has not
        answered keeps its last action, without an attempt (``late``).
        """
        if not self.started or self.done:
            return
        ri = self.world.batch.RI[0]
        decided, drives = [], {}
        for r in range(len(self.robots)):
            if not ri[r, engine.ALIVE]:
                continue
            if self.barrier.answered(r):
                self.last_action[r] = (*self.barrier.decided[r], self.barrier.drives[r])
                decided.append((r, *self.barrier.decided[r]))
                drives[r] = self.barrier.drives[r]
                continue
            self.counters['late'] += 1
            action, _, behaviour, drive = self.last_action.get(
                r, (0, False, engine.FORAGE, (0.0, 0.0)))
            decided.append((r, action, False, behaviour))
            drives[r] = drive
        self.world.begin(decided, drives)
        self.step_events, self.events_sent = [], 0
        self.proceed()

    def on_frame(self, robot: int, msg: IrFrame) -> None:
        """The IR channel: a frame of a mating's partner goes to the other one."""
        partner = self.exchanges.relay(robot, msg)
        if partner is None:
            self.counters['ir_dropped'] += 1
            return
        self.counters['ir_relayed'] += 1
        self.rx_pubs[partner].publish(msg)

    def on_genome(self, robot: int, msg: ColonyGenome) -> None:
        """A partner's report of the genome it received over IR; with both, the offspring."""
        why, done = self.exchanges.report(robot, int(msg.step), int(msg.agent),
                                          int(msg.partner), bool(msg.accepted), msg.genome)
        if why == 'ignored':
            self.counters['genome_reports_ignored'] += 1    # sent again, or of no mating
            return
        if why is not None:
            self.reject('genome_report', f'{self.robots[robot]}: {why}')
            return
        if done is None:
            return
        (ok_i, genes_i), (ok_j, genes_j) = done.received[done.i], done.received[done.j]
        self.counters['exchanges_done'] += 1
        if not self.realtime:
            self.world.mate(done.i, done.j, genes_i, genes_j, ok_i, ok_j, self.step_events)
            self.send_events()
            self.proceed()
            return
        births = []                        # realtime: the offspring now, whatever the step
        self.world.mate(done.i, done.j, genes_i, genes_j, ok_i, ok_j, births)
        for kind, robot_, agent, other in births:
            self.send_counted(robot_, kind, agent, other)

    def send_events(self, initiator: int = -1) -> None:
        """The step's events not sent yet, in order (``initiator``: the robot whose MATED
        says it starts the handshake).
        """
        for kind, robot, agent, other in self.step_events[self.events_sent:]:
            self.send_counted(robot, kind, agent, other,
                              kind == engine.EV_MATED and robot == initiator)
        self.events_sent = len(self.step_events)

    def send_counted(self, robot: int, kind: int, agent: int, other: int,
                     initiator: bool = False) -> None:
        genes = self.world.genome(robot) if kind == engine.EV_BORN else ()
        self.send_event(robot, kind, agent, other, genes, initiator)
        key = {engine.EV_MATED: 'matings', engine.EV_BORN: 'births',
               engine.EV_CAPTURED: 'captures'}[kind]
        self.counters[key] += 1

    def finish_step(self) -> bool:
        """Stage 5; what it gave goes to the agents; the report of a closing window. False
        when the run is over.
        """
        windows = int(self.world.batch.CI[0, engine.REPORTS])
        self.step_events = self.world.end(self.step_events)
        self.send_events()
        self.counters['steps'] = self.step
        closed = int(self.world.batch.CI[0, engine.REPORTS]) > windows
        if closed:
            self.publish_population(report=True)
        if self.step >= self.steps:
            self.finish(published=closed)
            return False
        return True

    def publish_markers(self) -> None:
        b = self.world.batch
        cp = b.cp
        self.marker_pub.publish(colony_markers(
            self.stamp(), float(cp['arena_size']), float(cp['body_radius']),
            float(b.camera['body_height']), float(cp['battery_radius']),
            float(cp['battery_height']), self.robots, b.poses[0], b.RI[0, :, engine.ALIVE],
            b.RF[0, :, engine.ENERGY], b.RI[0, :, engine.AGENT], b.batteries[0],
            self.mating_log.shown(self.step)))

    def send_event(self, robot: int, kind: int, agent: int, other: int, genes=(),
                   initiator: bool = False) -> None:
        self.sent[robot] += 1
        self.event_pubs[robot].publish(ColonyEvent(
            header=Header(stamp=self.stamp()), step=self.step, sequence=self.sent[robot],
            kind=kind, agent=int(agent), other=int(other), initiator=initiator,
            genome=[float(g) for g in genes]))

    def publish_population(self, report: bool = False) -> None:
        """The colony's agents, energies, genomes and totals; ``report``: with the row of the
        report window that has just closed.
        """
        b = self.world.batch
        ci = b.CI[0]
        windows = int(ci[engine.REPORTS])
        self.population_pub.publish(Population(
            header=Header(stamp=self.stamp()), step=self.step, robots=self.robots,
            agent=[int(a) for a in b.RI[0, :, engine.AGENT]],
            alive=[bool(a) for a in b.RI[0, :, engine.ALIVE]],
            energy=[float(e) for e in b.RF[0, :, engine.ENERGY]],
            gene_names=list(GENE_NAMES), genomes=[float(g) for g in b.genomes[0].ravel()],
            matings=int(ci[engine.N_MATINGS]), births=int(ci[engine.BIRTHS]),
            deaths=int(ci[engine.DEATHS]), captures=int(ci[engine.N_CAPTURES]),
            genomes_rejected=int(ci[engine.REJECTED]), windows=windows,
            report_names=REPORT_COLUMNS,
            report=[float(v) for v in b.reports[0, windows - 1]] if report else []))

    def finish(self, published: bool) -> None:
        b = self.world.batch
        if self.state_file:
            os.makedirs(os.path.dirname(os.path.abspath(self.state_file)), exist_ok=True)
            np.savez(self.state_file, energy=b.RF[..., engine.ENERGY],
                     counters=json.dumps(self.counters),
                     **{name: getattr(b, name) for name in STATE_ARRAYS})
        if not published:
            self.publish_population()
        ci = b.CI[0]
        self.get_logger().info(
            f'{self.step} steps done: {int(ci[engine.N_MATINGS])} matings, '
            f'{int(ci[engine.BIRTHS])} births, {int(ci[engine.DEATHS])} deaths, '
            f'{int(ci[engine.N_CAPTURES])} captures, population '
            f'{int(b.RI[0, :, engine.ALIVE].sum())}')
        self.done = True

    def on_shutdown(self) -> None:
        """The events and the population acknowledged by their readers (2 s at most in all)."""
        end = time.monotonic() + 2.0
        for pub in (*self.event_pubs, self.population_pub):
            pub.wait_for_all_acked(Duration(seconds=max(0.0, end - time.monotonic())))
        super().on_shutdown()


def main(args=None):
    return run(ColonySimNode, args)
