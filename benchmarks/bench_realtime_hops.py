#!/usr/bin/env python3
"""Where the realtime loop's time goes, hop by hop (issue 18, item 1).

The realtime graph (separate processes, as robots would run it; ``--composed`` also in one
process) runs for ``--seconds`` of wall time per case, in this tree and (``--old REV``) in an
earlier revision's built workspace (``baseline.workspace``), alternately. A watcher in the
run's process takes, for every camera frame of each robot, the moment each message it
caused was *published*: the DDS source timestamp of the frame (``camera/image_raw``), of the
vision state, of the learner's decision and of the wheels' ``cmd_vel``, all stamped with the
frame's stamp. Source timestamps are the publishers' own (one machine, one system clock), so
the watcher's own lateness counts for nothing. The simulator adds the last hop: from the
command's source timestamp to the moment it applied it.

Printed per case and robot, in wall ms (p50 / p99 / max):

* the hops: camera -> vision, vision -> learner (net of the profile's computational delay
  divided by k), learner -> wheels, wheels -> simulator (applied);
* the reaction: frame published -> command applied, net of the delay;
* the period jitter p99: |command period - 200 ms / k| of the commands as the simulator
  applied them, and of the frames as the camera published them;
* frames that got no state, no decision or no command (a trial's last frame may get none:
  the trial ended), and the simulator's own figures (sim time, cr_sim.realtime);
* a summary table, in sim ms: the reaction p99 and the period jitter p99 of the worse robot
  by both measures, and whether the case keeps up (issue 18's budgets: reaction p99 <= 10 ms
  over the profile's delay, period jitter p99 <= 5 ms).

    source install/setup.bash
    python benchmarks/bench_realtime_hops.py [--seconds 40] [--factors 1 5] \
        [--profiles simulation hardware] [--record] [--composed] [--old 10cf708 [--old-modes]]
"""
import argparse
from collections import defaultdict
import json
import math
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baseline  # noqa: E402,I100 (benchmarks/ is on sys.path from the line above)

ROOT = Path(__file__).resolve().parents[1]
#: the revision to compare with: before the robot interfaces and this realtime work
OLD = '10cf708'
ROBOTS = ('/cr1', '/cr2')
#: budgets of issue 18, ms at 1x (in sim time at k: wall ms x k)
REACTION_BUDGET_MS = 10.0
JITTER_BUDGET_MS = 5.0


def hops():
    """The loop's messages in order, each stamped with the camera frame's stamp: (name, topic,
    type). The wheel command is ``cmd_vel`` (TwistStamped), and in a revision before the robot
    interfaces ``wheels/cmd`` (WheelVelocities): both are watched, as ``command``.
    """
    from cr_interfaces.msg import Decision, VisualState
    from geometry_msgs.msg import TwistStamped
    from sensor_msgs.msg import Image
    loop = [('frame', 'camera/image_raw', Image), ('state', 'vision/state', VisualState),
            ('decision', 'learner/decision', Decision), ('command', 'cmd_vel', TwistStamped)]
    try:
        from cr_interfaces.msg import WheelVelocities
        loop.append(('command', 'wheels/cmd', WheelVelocities))
    except ImportError:
        pass
    return loop


class HopWatch:
    """The source timestamp of every message of the loop, by robot, message and stamp."""

    def __init__(self, node):
        from cr_common.node import STEP_QUEUE, subscribe_with_info
        from cr_interfaces.msg import TrialEvent
        from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
        self.sent = {ns: {name: {} for name, _, _ in hops()} for ns in ROBOTS}
        #: the stamps of the trials' STARTs: a frame period across one is no control period
        self.starts: list[int] = []
        self.start_kind = TrialEvent.START
        node.create_subscription(TrialEvent, '/trial_event', self.on_event, QoSProfile(
            depth=1000, reliability=QoSReliabilityPolicy.RELIABLE,
            durability=QoSDurabilityPolicy.TRANSIENT_LOCAL))
        for ns in ROBOTS:
            for name, topic, msg_type in hops():
                subscribe_with_info(node, msg_type, f'{ns}/{topic}',
                                    lambda m, info, ns=ns, name=name: self.keep(ns, name, m,
                                                                                info),
                                    STEP_QUEUE)

    def on_event(self, msg) -> None:
        if msg.kind == self.start_kind:
            self.starts.append(stamp_ns(msg.header.stamp))

    def keep(self, ns, name, msg, info) -> None:
        self.sent[ns][name].setdefault(stamp_ns(msg.header.stamp), info['source_timestamp'])


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stats(values_ms) -> dict:
    v = np.asarray(values_ms, dtype=float)
    if v.size == 0:
        return {'n': 0}
    return {'n': int(v.size), 'p50': round(float(np.percentile(v, 50)), 2),
            'p99': round(float(np.percentile(v, 99)), 2), 'max': round(float(v.max()), 2)}


NAMES = ('frame', 'state', 'decision', 'command')


def hop_figures(sent: dict, starts, delay_ms: float, factor: float) -> dict:
    """Each hop of each frame that went the whole way, in wall ms; the frames that did not."""
    frames = sent['frame']
    out = {'frames': len(frames)}
    hops = defaultdict(list)
    for stamp, t_frame in frames.items():
        times = [t_frame] + [sent[name].get(stamp) for name in NAMES[1:]]
        for name, t in zip(NAMES[1:], times[1:]):
            if t is None:
                out[f'no_{name}'] = out.get(f'no_{name}', 0) + 1
                break
        else:
            ms = np.diff(np.array(times, dtype=np.int64)) / 1e6
            hops['camera->vision'].append(ms[0])
            hops['vision->learner'].append(ms[1] - delay_ms / factor)
            hops['learner->wheels'].append(ms[2])
            hops['frame->command'].append((times[3] - times[0]) / 1e6 - delay_ms / factor)
    stamps = np.array(sorted(frames), dtype=np.int64)
    periods = np.diff(np.array([frames[s] for s in stamps], dtype=np.int64)) / 1e6
    # frame periods within a trial (a pause between trials is no period)
    trial_of = np.searchsorted(np.sort(np.array(starts, dtype=np.int64)), stamps, 'right')
    within = np.diff(trial_of) == 0
    deviation = np.abs(periods - 200.0 / factor)
    out['frame_jitter_p99_ms'] = round(float(np.percentile(
        deviation[within], 99)), 2) if within.any() else None
    # the worst periods within a trial, to tell where they are: (stamp s, period ms, ms since
    # its trial's START)
    worst = [int(j) for j in np.argsort(-np.where(within, deviation, -1.0))[:3] if within[j]]
    starts_sorted = np.sort(np.array(starts, dtype=np.int64))
    out['worst_frame_periods'] = [
        (round(stamps[j + 1] / 1e9, 3), round(float(periods[j]), 1),
         round((stamps[j + 1] - starts_sorted[trial_of[j + 1] - 1]) / 1e6, 1)
         if trial_of[j + 1] > 0 else None) for j in worst]
    out.update({k: stats(v) for k, v in hops.items()})
    return out


def run_case(profile: str, factor: float, seconds: float, record: bool, seed: int,
             composed: bool = False, rt_priority: int = 0) -> dict:
    """One window of the realtime graph of this process's workspace; its figures."""
    from cr_bringup.graph import graph_nodes
    from cr_bringup.graph_run import GraphRun
    from cr_sim.config import load
    config = load(None, [f'profile={profile}'])
    delay_ms = 1000.0 * config['control.delay']
    with tempfile.TemporaryDirectory(prefix='cr_hops_') as tmp:
        run_dir = Path(tmp)
        run = GraphRun(graph_nodes(seed=seed, trials=0, mode='realtime', use_macros=True,
                                   config=config, run_dir=run_dir, observers=1,
                                   real_time_factor=factor, record=record), run_dir,
                       **({'composed': True} if composed else {}),
                       **({'rt_priority': rt_priority} if rt_priority else {}))
        watch = None
        try:
            watch = HopWatch(run.node)
            end = time.monotonic() + seconds
            run.spin_until(lambda: time.monotonic() > end, seconds + 120, 'the window')
            fresh = time.monotonic() + 1.5           # one more diagnostics period
            run.spin_until(lambda: time.monotonic() > fresh and '/simulator' in run.diagnostics,
                           60, 'the simulator diagnostics')
            sim = dict(run.diagnostics['/simulator'])
        finally:
            run.close(check=False)
            if watch is not None and not any(any(by_frame.values())
                                             for by_frame in watch.sent.values()):
                kept = Path(tempfile.gettempdir()) / f'cr_hops_failed_{time.time_ns()}'
                shutil.copytree(run_dir / 'logs', kept)      # a case that never ran
                print(f'no frame in the window: the logs are in {kept}', file=sys.stderr)
    case = {'profile': profile, 'k': factor, 'record': record, 'delay_ms': delay_ms,
            'composed': composed, 'rt_priority': rt_priority}
    for ns in ROBOTS:
        r = ns.strip('/')
        case[r] = hop_figures(watch.sent[ns], watch.starts, delay_ms, factor)
        case[r]['simulator'] = {k[len(r) + 1:]: v for k, v in sim.items()
                                if k.startswith(r + '_')}
    return case


def summary(case: dict) -> dict:
    """The worse robot's figures, in sim ms: reaction p99 (outside: frame published ->
    command published; simulator: frame stamp -> command applied, both net of the delay),
    period jitter p99 (outside: frames; simulator: commands applied), and whether both are in
    the budgets.
    """
    k = case['k']
    out = {}
    rs = [case[ns.strip('/')] for ns in ROBOTS]
    out['reaction_p99'] = max(r.get('frame->command', {}).get('p99', float('inf'))
                              for r in rs) * k
    out['sim_reaction_p99'] = max(float(r['simulator'].get('latency_p99_ms', 'inf'))
                                  for r in rs) - case['delay_ms']
    out['frame_jitter_p99'] = max(float(r['frame_jitter_p99_ms'] or 'inf') for r in rs) * k
    out['sim_jitter_p99'] = max(float(r['simulator'].get('period_jitter_p99_ms', 'inf'))
                                for r in rs)
    out['missing'] = sum(r.get(f'no_{n}', 0) for r in rs for n in NAMES[1:])
    out['keeps_up'] = (max(out['reaction_p99'], out['sim_reaction_p99']) <= REACTION_BUDGET_MS
                       and max(out['frame_jitter_p99'], out['sim_jitter_p99'])
                       <= JITTER_BUDGET_MS)
    return {key: (round(v, 2) if isinstance(v, float) else v) for key, v in out.items()}


def worker(args) -> int:
    """One case in this process's workspace, as one JSON line."""
    case = run_case(args.profiles[0], args.factors[0], args.seconds, args.record, args.seed,
                    args.composed, args.rt_priority)
    print(json.dumps(case), flush=True)
    return 0


def run_in(tree: Path, args, profile: str, factor: float, record: bool,
           composed: bool, rt_priority: int = 0) -> dict:
    command = [sys.executable, str(Path(__file__).resolve()), '--worker', '--profiles',
               profile, '--factors', str(factor), '--seconds', str(args.seconds), '--seed',
               str(args.seed)] + ['--record'] * record + ['--composed'] * composed + \
        ['--rt-priority', str(rt_priority)] * bool(rt_priority)
    out = subprocess.run(baseline.sourced(tree, command), capture_output=True, text=True,
                         cwd=tree, timeout=args.seconds + 900)
    if out.returncode != 0:
        raise RuntimeError(f'a run in {tree} failed:\n{out.stdout[-2000:]}{out.stderr[-3000:]}')
    return json.loads(out.stdout.strip().splitlines()[-1])


def print_case(case: dict) -> None:
    print(f"\n== {case.get('tree', 'this tree')}: {case['profile']} profile, k = {case['k']:g}, "
          f"{'composed' if case['composed'] else 'separate processes'}"
          f"{', SCHED_FIFO ' + str(case['rt_priority']) if case.get('rt_priority') else ''}"
          ', recording '
          f"{'on' if case['record'] else 'off'} (delay {case['delay_ms']:.0f} ms, net) ==")
    for r in (ns.strip('/') for ns in ROBOTS):
        c = case[r]
        print(f'{r}: {c["frames"]} frames; without state/decision/command: '
              f'{c.get("no_state", 0)}/{c.get("no_decision", 0)}/{c.get("no_command", 0)}; '
              f'frame period jitter p99 {c["frame_jitter_p99_ms"]} ms (worst: stamp s, '
              f'period ms, since START ms: {c["worst_frame_periods"]})')
        for hop in ('camera->vision', 'vision->learner', 'learner->wheels', 'frame->command'):
            s = c.get(hop, {'n': 0})
            if s['n']:
                print(f'  {hop:16s} p50 {s["p50"]:8.2f}  p99 {s["p99"]:8.2f}  max '
                      f'{s["max"]:8.2f} ms  (n {s["n"]})')
        sim = c['simulator']
        print('  simulator: ' + ', '.join(f'{k} {v}' for k, v in sorted(sim.items())))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=40.0, help='wall s per case (40)')
    p.add_argument('--factors', type=float, nargs='+', default=[1.0])
    p.add_argument('--profiles', nargs='+', default=['simulation', 'hardware'])
    p.add_argument('--record', action='store_true', help='also each case with recording on')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--composed', action='store_true',
                   help='also each case with every node in one process (cr_bringup.container)')
    p.add_argument('--old', default=None, metavar='REV',
                   help=f'also each case in revision REV (e.g. {OLD}), side by side')
    p.add_argument('--old-modes', action='store_true',
                   help='run --old in every mode and scheduler too (default: separate only)')
    p.add_argument('--rt-priority', type=int, default=0, metavar='P',
                   help='also each case of this tree with its nodes under SCHED_FIFO at P '
                        '(GraphRun rt_priority; root or ulimit -r)')
    p.add_argument('--load', type=int, default=0, metavar='N',
                   help='N processes spinning at normal priority during every case (the '
                        "machine's other work)")
    p.add_argument('--out', type=Path, default=None, help='JSON of every case')
    p.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        return worker(args)
    from cr_common.processes import claim_domain_id
    _domain, _lock = claim_domain_id()          # the workers inherit the domain
    trees = {'this tree': ROOT}
    if args.old:
        print(f'building {args.old} (once, cached under {tempfile.gettempdir()}) ...',
              flush=True)
        trees = {args.old: baseline.workspace(args.old), **trees}
    cases = []
    probes = [machine_probe()]
    spinners = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
                for _ in range(args.load)]
    try:
        run_cases(args, trees, cases)
    finally:
        for spinner in spinners:
            spinner.kill()
    probes.append(machine_probe())
    if args.load:
        print(f'\n(every case with {args.load} processes spinning at normal priority)')
    print_summary(cases)
    print(f'machine probe before / after the cases: {probes[0]:.2f} / {probes[1]:.2f} s '
          f"(the batch engine's 10 trials with rendered vision, one core; {PROBE_FAST:g} s "
          'on this 2-core machine on a fast day: the same case varies with it)')
    if args.out:
        args.out.write_text(json.dumps(cases, indent=1) + '\n')
    return 0


#: s the machine probe took on this 2-core machine on a fast day (2026-12-21 11:55 UTC)
PROBE_FAST = 0.34


def machine_probe() -> float:
    """Seconds of the batch engine's 10 trials with rendered vision (the graph's own work per
    step, without the middleware) in this process, best of 3: how fast this machine is now.
    """
    from cr_sim.trial import run_trials
    from cr_study.batch import BatchSettings
    settings = BatchSettings(vision='rendered')
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        run_trials(settings.task(), settings.learners('macros'), 1, [0], 10)
        best = min(best, time.perf_counter() - start)
    return best


def run_cases(args, trees: dict, cases: list) -> None:
    for profile in args.profiles:
        for factor in args.factors:
            for record in ((False, True) if args.record else (False,)):
                for name, tree in trees.items():
                    new = name == 'this tree'
                    every = new or args.old_modes
                    for composed in (False, True) if args.composed and every else (False,):
                        for rt in (0, args.rt_priority) if args.rt_priority and every else (0,):
                            case = run_in(tree, args, profile, factor, record, composed, rt)
                            case['tree'] = name
                            case['summary'] = summary(case)
                            print_case(case)
                            cases.append(case)


def print_summary(cases: list) -> None:
    print(f'\nsummary, sim ms, the worse robot (budgets: reaction p99 <= '
          f'{REACTION_BUDGET_MS:g}, period jitter p99 <= {JITTER_BUDGET_MS:g}, by both '
          'measures):')
    print(f'{"tree":>9} {"processes":>9} {"fifo":>4} {"profile":>10} {"k":>3} {"rec":>3} '
          f'{"reaction p99 out/sim":>21} {"jitter p99 out/sim":>19} {"missing":>7} keeps up')
    for c in cases:
        m = c['summary']
        print(f'{c["tree"]:>9} {"composed" if c["composed"] else "separate":>9} '
              f'{c.get("rt_priority") or "-":>4} '
              f'{c["profile"]:>10} {c["k"]:3g} {"on" if c["record"] else "off":>3} '
              f'{m["reaction_p99"]:10.1f} /{m["sim_reaction_p99"]:8.1f} '
              f'{m["frame_jitter_p99"]:9.1f} /{m["sim_jitter_p99"]:7.1f} {m["missing"]:7d} '
              f'{"yes" if m["keeps_up"] else "no"}')


if __name__ == '__main__':
    sys.exit(main())
