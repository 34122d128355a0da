#!/usr/bin/env python3
"""Fuzz campaign of the whole node graph: many batches of generated messages of every
subscribed type (src/cr_bringup/test/graph_fuzz.py) published into one running graph of real
processes.

Every ``--check-every`` batches it waits (at most ``--stall-timeout`` s of wall time) for the
simulator to have stepped since the last check: a graph that does not is a stall. A node
that exits is a crash. At the end: two more trials must end, every node must stop with exit
code 0, the learners' weights must be finite, and each node must have counted at least the
rejections the checks of cr_common.validate call for. Prints the figures: inputs tried per
topic, stalls, crashes, rejections per node.

    source install/setup.bash
    python scripts/fuzz_graph.py --batches 1000 [--max-seconds 300] [--mode realtime] [--seed 0]

The test suite runs a short version of this (src/cr_bringup/test/test_fuzz_graph.py).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
import sys
import tempfile
import time

from cr_bringup.graph import graph_nodes, ROBOTS
from cr_bringup.graph_run import GraphRun, NodeFailed
from cr_common.processes import claim_domain_id
from cr_learner import checkpoint
from cr_sim.config import load
from hypothesis import given, HealthCheck, Phase, seed, settings
from hypothesis import strategies as st
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'src' / 'cr_bringup' / 'test'))
import graph_fuzz as fuzz  # noqa: E402,I100 -- test tooling, beside the tests

#: Counters of the nodes that say how the graph got over bad input: steps and ENDs sent
#: again, stale states, references dropped, realtime clock jumps not driven.
RECOVERY = ('retransmits', 'stale', 'references_dropped', 'clock_jumps', 'books_repeated',
            'retransmitted')


class _Stop(BaseException):
    """Ends the campaign early (a failure, or the time is up); hypothesis lets a
    BaseException through without shrinking.
    """


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--batches', type=int, default=1000)
    p.add_argument('--max-batch', type=int, default=8, help='messages per batch, at most')
    p.add_argument('--check-every', type=int, default=25)
    p.add_argument('--stall-timeout', type=float, default=180.0)
    p.add_argument('--max-seconds', type=float, default=0.0,
                   help='stop injecting after this many s of wall time (0 = all the batches)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep')
    p.add_argument('--seed', type=int, default=0, help='hypothesis seed and graph seed')
    p.add_argument('--out', type=Path, default=None, help='write the figures as JSON here')
    args = p.parse_args(argv)

    domain, _lock = claim_domain_id()
    run_dir = Path(tempfile.mkdtemp(prefix='fuzz_graph_'))
    config = load(sets=['profile=hardware']) if args.mode == 'realtime' else None
    run = GraphRun(graph_nodes(seed=args.seed, trials=0, mode=args.mode, use_macros=True,
                               config=config, run_dir=run_dir, observers=1), run_dir)
    injector = fuzz.Injector(run.node)
    figures = {'mode': args.mode, 'seed': args.seed, 'domain': domain, 'batches': 0,
               'stalls': 0, 'crashes': {}, 'stall_at': []}
    t0 = time.monotonic()
    state = {'last_steps': 0.0, 'since_check': 0}

    def steps():
        return run.counter('/simulator', 'steps')

    try:
        run.spin_until(lambda: run.counter('/simulator', 'trials') >= 1, 900, 'the first trial')
        run.spin_until(injector.matched, 120, 'the subscribers of every input')
        injector.handshake(run)
        state['last_steps'] = steps()

        @seed(args.seed)
        @settings(max_examples=args.batches, deadline=None, database=None,
                  phases=(Phase.generate,), suppress_health_check=list(HealthCheck))
        @given(st.lists(fuzz.message_specs(), min_size=1, max_size=args.max_batch))
        def inject(batch):
            if figures['crashes'] or figures['stalls']:
                raise _Stop()               # stop at the first failure; keep its figures
            if args.max_seconds and time.monotonic() - t0 > args.max_seconds:
                raise _Stop()               # the time is up: the rest are not sent
            injector.trial = int(run.counter('/simulator', 'trials'))
            for topic, spec in batch:
                injector.publish(topic, spec)
            for _ in range(4):
                run.executor.spin_once(timeout_sec=0.01)
            figures['batches'] += 1
            state['since_check'] += 1
            if run.failed():
                figures['crashes'] = run.failed()
                return
            if state['since_check'] >= args.check_every:
                state['since_check'] = 0
                before = state['last_steps']
                try:
                    run.spin_until(lambda: steps() > before, args.stall_timeout, 'a step')
                except NodeFailed as err:
                    if run.failed():
                        figures['crashes'] = run.failed()
                    else:
                        figures['stalls'] += 1
                        figures['stall_at'].append(figures['batches'])
                        figures['diagnostics_at_stall'] = dict(sorted(run.diagnostics.items()))
                    print(f'fuzz: {err}', file=sys.stderr)
                state['last_steps'] = steps()
                print(f'fuzz: {figures["batches"]} batches, {sum(injector.sent.values())} '
                      f'messages, {int(steps())} steps, '
                      f'{int(run.counter("/simulator", "trials"))} trials, '
                      f'{time.monotonic() - t0:.0f} s', flush=True)

        try:
            inject()
        except _Stop:
            pass
        if not (figures['crashes'] or figures['stalls']):
            ended = run.counter('/simulator', 'trials')
            run.spin_until(lambda: run.counter('/simulator', 'trials') >= ended + 2,
                           args.stall_timeout * 4, 'two more trials after the campaign')
            time.sleep(2.0)
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                run.executor.spin_once(timeout_sec=0.05)
    except NodeFailed as err:
        print(f'fuzz: {err}', file=sys.stderr)
        if run.failed():
            figures['crashes'] = run.failed()
        else:
            figures['stalls'] += 1
    finally:
        codes = run.close(check=False)
    figures['exit_codes'] = codes
    figures['seconds'] = round(time.monotonic() - t0, 1)
    figures['messages'] = sum(injector.sent.values())
    figures['per_topic'] = injector.sent
    figures['steps'] = int(run.counter('/simulator', 'steps'))
    figures['trials'] = int(run.counter('/simulator', 'trials'))
    figures['rejected'] = {n: fuzz.rejected_total(d) for n, d in sorted(run.diagnostics.items())}
    figures['rejected_by_reason'] = {
        n: {k: int(x) for k, x in d.items() if k.startswith(('rejected', 'frames_rejected'))
            and int(x)} for n, d in sorted(run.diagnostics.items())}
    figures['recovered'] = {   # how the graph got over what it was sent
        n: {k: int(float(d[k])) for k in RECOVERY if k in d and float(d[k])}
        for n, d in sorted(run.diagnostics.items())}
    required = injector.required()
    figures['must_reject'] = dict(sorted(required.items()))
    figures['undercounted'] = {k: (n, counted) for k, (counted, n) in injector.short(run).items()}
    finite = True
    for ns, _, _ in ROBOTS:
        path = run_dir / f'{ns.strip("/")}_learner.npz'
        if path.exists():
            agent = checkpoint.load(path)
            finite &= bool(np.isfinite(agent.theta).all() and np.isfinite(agent.traces).all())
    figures['weights_finite'] = finite
    print(json.dumps(figures, indent=1, sort_keys=True))
    if args.out:
        args.out.write_text(json.dumps(figures, indent=1, sort_keys=True) + '\n')
    ok = (not figures['crashes'] and not figures['stalls'] and finite
          and all(c == 0 for c in codes.values()) and not figures['undercounted'])
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
