#!/usr/bin/env python3
"""Where the realtime loop's time goes, hop by hop (issue 18, item 1).

The realtime graph (separate processes, as robots would run it) runs for ``--seconds`` of
wall time per case. A watcher in this process takes, for every camera frame of each robot,
the moment each message it caused was *published*: the DDS source timestamp of the frame
(``camera/image_raw``), of the vision state, of the learner's decision and of the wheels'
``cmd_vel``, all stamped with the frame's stamp. Source timestamps are the publishers' own
(one machine, one system clock), so the watcher's own lateness counts for nothing. The
simulator adds the last hop: from the command's source timestamp to the moment it applied it.

Printed per case and robot, in wall ms (p50 / p99 / max):

* the hops: camera -> vision, vision -> learner (net of the profile's computational delay
  divided by k), learner -> wheels, wheels -> simulator (applied);
* the reaction: frame published -> command applied, net of the delay;
* the period jitter p99: |command period - 200 ms / k| of the commands as the simulator
  applied them, and of the frames as the camera published them;
* frames that got no state, no decision or no command (a trial's last frame may get none:
  the trial ended), and the simulator's own figures (sim time, cr_sim.realtime).

    source install/setup.bash
    python benchmarks/bench_realtime_hops.py [--seconds 40] [--factors 1 5] \
        [--profiles simulation hardware] [--record] [--composed]
"""
import argparse
from collections import defaultdict
import json
from pathlib import Path
import tempfile
import time

from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.node import EVENT_HISTORY, stamp_ns, STEP_QUEUE, subscribe_with_info
from cr_common.processes import claim_domain_id
from cr_interfaces.msg import Decision, TrialEvent, VisualState
from cr_sim.config import load
from geometry_msgs.msg import TwistStamped
import numpy as np
from sensor_msgs.msg import Image

ROBOTS = ('/cr1', '/cr2')
#: the loop's messages in order, each stamped with the camera frame's stamp
HOPS = (('frame', 'camera/image_raw', Image), ('state', 'vision/state', VisualState),
        ('decision', 'learner/decision', Decision), ('command', 'cmd_vel', TwistStamped))


class HopWatch:
    """The source timestamp of every message of the loop, by robot, message and stamp."""

    def __init__(self, node):
        self.sent = {ns: {name: {} for name, _, _ in HOPS} for ns in ROBOTS}
        #: the stamps of the trials' STARTs: a frame period across one is no control period
        self.starts: list[int] = []
        node.create_subscription(TrialEvent, '/trial_event', self.on_event, EVENT_HISTORY)
        for ns in ROBOTS:
            for name, topic, msg_type in HOPS:
                subscribe_with_info(node, msg_type, f'{ns}/{topic}',
                                    lambda m, info, ns=ns, name=name: self.keep(ns, name, m,
                                                                                info),
                                    STEP_QUEUE)

    def on_event(self, msg) -> None:
        if msg.kind == TrialEvent.START:
            self.starts.append(stamp_ns(msg.header.stamp))

    def keep(self, ns, name, msg, info) -> None:
        self.sent[ns][name].setdefault(stamp_ns(msg.header.stamp), info['source_timestamp'])


def stats(values_ms) -> dict:
    v = np.asarray(values_ms, dtype=float)
    if v.size == 0:
        return {'n': 0}
    return {'n': int(v.size), 'p50': round(float(np.percentile(v, 50)), 2),
            'p99': round(float(np.percentile(v, 99)), 2), 'max': round(float(v.max()), 2)}


def hop_figures(sent: dict, starts, delay_ms: float, factor: float) -> dict:
    """Each hop of each frame that went the whole way, in wall ms; the frames that did not."""
    frames = sent['frame']
    out = {'frames': len(frames)}
    hops = defaultdict(list)
    for stamp, t_frame in frames.items():
        times = [t_frame] + [sent[name].get(stamp) for name, _, _ in HOPS[1:]]
        for (name, _, _), t in zip(HOPS[1:], times[1:]):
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
    out['frame_jitter_p99_ms'] = round(float(np.percentile(
        np.abs(periods[within] - 200.0 / factor), 99)), 2) if within.any() else None
    out.update({k: stats(v) for k, v in hops.items()})
    return out


def run_case(profile: str, factor: float, seconds: float, record: bool, seed: int,
             composed: bool = False) -> dict:
    config = load(None, [f'profile={profile}'])
    delay_ms = 1000.0 * config['control.delay']
    with tempfile.TemporaryDirectory(prefix='cr_hops_') as tmp:
        run_dir = Path(tmp)
        run = GraphRun(graph_nodes(seed=seed, trials=0, mode='realtime', use_macros=True,
                                   config=config, run_dir=run_dir, observers=1,
                                   real_time_factor=factor, record=record), run_dir,
                       composed=composed)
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
    case = {'profile': profile, 'k': factor, 'record': record, 'delay_ms': delay_ms,
            'composed': composed}
    for ns in ROBOTS:
        r = ns.strip('/')
        case[r] = hop_figures(watch.sent[ns], watch.starts, delay_ms, factor)
        case[r]['simulator'] = {k[len(r) + 1:]: v for k, v in sim.items()
                                if k.startswith(r + '_')}
    return case


def print_case(case: dict) -> None:
    print(f"\n== {case['profile']} profile, k = {case['k']:g}, "
          f"{'composed' if case['composed'] else 'separate processes'}, recording "
          f"{'on' if case['record'] else 'off'} (delay {case['delay_ms']:.0f} ms, net) ==")
    for r in (ns.strip('/') for ns in ROBOTS):
        c = case[r]
        print(f'{r}: {c["frames"]} frames; without state/decision/command: '
              f'{c.get("no_state", 0)}/{c.get("no_decision", 0)}/{c.get("no_command", 0)}; '
              f'frame period jitter p99 {c["frame_jitter_p99_ms"]} ms')
        for hop in ('camera->vision', 'vision->learner', 'learner->wheels', 'frame->command'):
            s = c.get(hop, {'n': 0})
            if s['n']:
                print(f'  {hop:16s} p50 {s["p50"]:8.2f}  p99 {s["p99"]:8.2f}  max '
                      f'{s["max"]:8.2f} ms  (n {s["n"]})')
        sim = c['simulator']
        print('  simulator: ' + ', '.join(f'{k} {v}' for k, v in sorted(sim.items())))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--seconds', type=float, default=40.0, help='wall s per case (40)')
    p.add_argument('--factors', type=float, nargs='+', default=[1.0])
    p.add_argument('--profiles', nargs='+', default=['simulation', 'hardware'])
    p.add_argument('--record', action='store_true', help='also each case with recording on')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--composed', action='store_true',
                   help='also each case with every node in one process (cr_bringup.container)')
    p.add_argument('--out', type=Path, default=None, help='JSON of every case')
    args = p.parse_args()
    _domain, _lock = claim_domain_id()
    cases = []
    for profile in args.profiles:
        for factor in args.factors:
            for record in ((False, True) if args.record else (False,)):
                for composed in ((False, True) if args.composed else (False,)):
                    case = run_case(profile, factor, args.seconds, record, args.seed,
                                    composed)
                    print_case(case)
                    cases.append(case)
    if args.out:
        args.out.write_text(json.dumps(cases, indent=1))


if __name__ == '__main__':
    main()
