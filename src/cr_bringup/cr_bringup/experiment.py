"""experiment: start the whole graph as separate processes, run N trials, summarize, shut down.

    ros2 run cr_bringup experiment --trials 300            # with macros, then without
    python -m cr_bringup.experiment --trials 100 --conditions macros --seed 3

For each condition it starts the simulator and, per robot namespace, vision, learner, wheels
and ir_link (the processes of :func:`cr_bringup.graph.graph_nodes`), and the recorder (unless
``--no-record``), in an isolated ROS domain (localhost-only discovery, a domain id no other
run on this machine holds). The recorder writes every topic (or those of
``--record-topics``) to the MCAP bag ``<out>/<condition>/bag``; the first trial starts only
once it has subscribed, so the bag holds every step. An existing bag is never overwritten:
the launcher refuses before it starts anything. It follows ``/trial_event`` with a progress
bar, and when the simulator has run the trials it stops every process (SIGINT, then SIGTERM,
then SIGKILL: no orphans). Ctrl-C stops them the same way. It then prints a summary (reward
per trial, actions per mating, learning time) and each bag's path and size, writes
``trials.csv`` and ``summary.json`` under ``--out`` and, with both conditions, the plots.
The exit code is 0 when every node ran and stopped cleanly, 1 when a node failed (its log is
printed) or a bag exists, 130 on Ctrl-C.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Optional

from cr_bag.bag import BagReader, bag_files_in, format_summary
from cr_bringup.graph import MODES, graph_nodes
from cr_bringup.graph_run import GraphRun, NodeFailed
from cr_common.processes import claim_domain_id

CONDITIONS = {'macros': True, 'no_macros': False}   # the batch engine's names


@dataclass
class TrialResult:
    """One trial as the simulator announced it (per robot: sender, receiver)."""

    condition: str
    trial: int
    reward_sender: float
    reward_receiver: float
    actions_sender: int
    actions_receiver: int
    learning_time_sender: float
    learning_time_receiver: float
    truncated: bool


class BagExists(RuntimeError):
    """A condition's bag directory already holds a bag."""


def bag_dir(out: Path, condition: str) -> Path:
    """Where the recorder writes the bag of one condition."""
    return Path(out) / condition / 'bag'


def check_no_bag(out: Path, conditions) -> None:
    """Raise BagExists when the bag directory of one of ``conditions`` holds a bag."""
    for condition in conditions:
        path = bag_dir(out, condition)
        if bag_files_in(path):
            raise BagExists(f'{path} already holds a bag; refusing to overwrite it '
                            f'(choose another --out, or --no-record)')


def run_condition(condition: str, trials: int, seed: int, mode: str, out: Path,
                  record: bool = False, record_topics=(), progress: bool = True,
                  timeout: float = 0.0, params_file: Optional[Path] = None,
                  compute_delay: float = 0.0, on_trial=None,
                  problems: Optional[list] = None) -> list[TrialResult]:
    """Run one condition's graph until ``trials`` trials have ended; raise NodeFailed if a node
    fails. ``record``: to :func:`bag_dir` (``record_topics``: exact names, empty = all); an
    existing bag raises BagExists before anything starts. ``timeout`` (s, 0 = none) bounds
    the whole run. A node that did not stop cleanly *after* the run completed is appended to
    ``problems`` when it is given (the results stand), else raises NodeFailed."""
    if record:
        check_no_bag(out, [condition])
    run_dir = out / condition
    run_info = {'condition': condition, 'seed': seed, 'trials': trials, 'mode': mode}
    specs = graph_nodes(seed=seed, trials=trials, mode=mode, use_macros=CONDITIONS[condition],
                        run_dir=run_dir, record=record, record_topics=record_topics,
                        run_info=run_info, compute_delay=compute_delay, observers=1)
    results: list[TrialResult] = []
    bar = _progress_bar(trials, condition, progress)

    def on_end(msg):
        results.append(TrialResult(condition, msg.trial, *msg.reward,
                                   *(int(a) for a in msg.actions), *msg.learning_time,
                                   msg.truncated))
        bar.update(1)
        bar.set_postfix(reward=f'{msg.reward[0]:+.0f}', actions=int(msg.actions[0]))
        if on_trial is not None:
            on_trial(results[-1])

    run = GraphRun(specs, run_dir, params_file, on_end=on_end)
    finished = False
    try:
        run.wait_finished(timeout)
        finished = True
    finally:
        bar.close()
        try:
            run.close(check=finished)
        except NodeFailed as err:
            if problems is None:
                raise
            problems.append(f'{condition}: {err}')
            print(f'experiment: WARNING: {condition}: the run completed, but {err}',
                  file=sys.stderr)
    return sorted(results, key=lambda r: r.trial)


def _progress_bar(total: int, condition: str, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, desc=f'{condition:>9}', unit='trial', disable=not enabled,
                dynamic_ncols=True, file=sys.stderr)


def summarize(results: list[TrialResult]) -> dict:
    """Reward per trial, actions per mating and learning time (the sender's, like Fig 3)."""
    import numpy as np
    n = len(results)
    if n == 0:
        return {'trials': 0}
    rewards = np.array([r.reward_sender for r in results])
    mated = [r for r in results if not r.truncated]
    actions = np.array([r.actions_sender for r in mated]) if mated else np.array([np.nan])
    quarter = max(1, n // 5)
    return {
        'trials': n,
        'matings': len(mated),
        'truncated': n - len(mated),
        'mean_reward': float(rewards.mean()),
        'mean_reward_first_20pct': float(rewards[:quarter].mean()),
        'mean_reward_last_20pct': float(rewards[-quarter:].mean()),
        'mean_actions_per_mating': float(np.nanmean(actions)),
        'mean_actions_per_mating_second_half': float(np.mean(
            [r.actions_sender for r in mated[len(mated) // 2:]] or [np.nan])),
        'learning_time_s': float(sum(r.learning_time_sender for r in results)),
    }


def write_results(out: Path, results: dict[str, list[TrialResult]], args: dict) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    rows = [asdict(r) for rs in results.values() for r in rs]
    with open(out / 'trials.csv', 'w', newline='') as f:
        if rows:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    summary = {'settings': args, 'conditions': {c: summarize(rs) for c, rs in results.items()}}
    (out / 'summary.json').write_text(json.dumps(summary, indent=2, sort_keys=True))
    return summary


def print_summary(summary: dict) -> None:
    keys = ('trials', 'matings', 'truncated', 'mean_reward', 'mean_reward_first_20pct',
            'mean_reward_last_20pct', 'mean_actions_per_mating',
            'mean_actions_per_mating_second_half', 'learning_time_s')
    conditions = list(summary['conditions'])
    print('\n' + f'{"sender":<38}' + ''.join(f'{c:>14}' for c in conditions))
    for key in keys:
        cells = []
        for c in conditions:
            v = summary['conditions'][c].get(key, float('nan'))
            cells.append(f'{v:>14.2f}' if isinstance(v, float) else f'{v:>14}')
        print(f'{key:<38}' + ''.join(cells))


def parse_args(argv=None):
    p = argparse.ArgumentParser(prog='experiment', description=__doc__.split('\n\n')[0])
    p.add_argument('--trials', type=_positive, default=300, help='trials per condition (300)')
    p.add_argument('--seed', type=_non_negative, default=0, help='experiment seed (0)')
    p.add_argument('--conditions', nargs='+', choices=list(CONDITIONS),
                   default=list(CONDITIONS), help='which conditions, in order (both)')
    p.add_argument('--mode', choices=MODES, default='lockstep', help='lockstep (default) or realtime')
    p.add_argument('--compute-delay', type=float, default=0.0,
                   help='s between a state and its decision in each learner (paper: 0.24)')
    p.add_argument('--out', type=Path, default=None, help='output folder (runs/<time>)')
    p.add_argument('--no-record', action='store_true',
                   help='do not record (default: each condition to <out>/<condition>/bag)')
    p.add_argument('--record-topics', nargs='+', default=[], metavar='TOPIC',
                   help='topics to record (exact names; default: every topic)')
    p.add_argument('--timeout', type=float, default=0.0, help='s per condition (0 = none)')
    p.add_argument('--params-file', type=Path, default=None, help='parameter YAML')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    args = p.parse_args(argv)
    if args.out is None:
        args.out = Path('runs') / time.strftime('%Y%m%d-%H%M%S')
    return args


def _positive(text):
    v = int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {v}')
    return v


def _non_negative(text):
    v = int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {v}')
    return v


def main(argv=None) -> int:
    args = parse_args(argv)
    domain, _lock = claim_domain_id()
    print(f'experiment: {args.trials} {args.mode} trials per condition ({", ".join(args.conditions)}), '
          f'seed {args.seed}, ROS_DOMAIN_ID={domain}, output {args.out}', flush=True)
    record = not args.no_record
    if record:
        try:
            check_no_bag(args.out, args.conditions)
        except BagExists as err:
            print(f'experiment: {err}', file=sys.stderr)
            return 1
    results: dict[str, list[TrialResult]] = {}
    problems: list[str] = []
    code = 0
    t0 = time.monotonic()
    try:
        for condition in args.conditions:
            tc = time.monotonic()
            results[condition] = run_condition(
                condition, args.trials, args.seed, args.mode, args.out, record=record,
                record_topics=args.record_topics, progress=not args.no_progress,
                timeout=args.timeout, params_file=args.params_file,
                compute_delay=args.compute_delay, problems=problems)
            steps = sum(r.learning_time_sender for r in results[condition]) / 0.2
            print(f'{condition}: {len(results[condition])} trials in {time.monotonic() - tc:.1f} s '
                  f'wall ({steps:.0f} learning steps of the sender)', flush=True)
            if record:
                info = BagReader(bag_dir(args.out, condition)).info()
                print(f'{condition}: bag {format_summary(info)}', flush=True)
    except NodeFailed as err:
        print(f'experiment: FAILED: {err}', file=sys.stderr)
        code = 1
    except KeyboardInterrupt:
        print('experiment: interrupted; every node was stopped', file=sys.stderr)
        code = 130
    if results:
        summary = write_results(args.out, results, {k: str(v) for k, v in vars(args).items()})
        print_summary(summary)
        plot_paths = plot_results(args.out, results)
        print(f'\nwritten: {args.out / "trials.csv"}, {args.out / "summary.json"}'
              + ''.join(f', {p}' for p in plot_paths))
    if problems and code == 0:
        print(f'experiment: {len(problems)} node(s) did not stop cleanly (see above): exit 1',
              file=sys.stderr)
        code = 1
    print(f'total {time.monotonic() - t0:.1f} s')
    return code


def plot_results(out: Path, results: dict[str, list[TrialResult]]) -> list[Path]:
    """Reward per trial over learning time and actions per mating, per condition (PNG)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for condition, rs in results.items():
        if not rs:
            continue
        t = np.cumsum([r.learning_time_sender for r in rs])
        reward = np.array([r.reward_sender for r in rs])
        k = min(10, len(rs))
        smooth = np.convolve(reward, np.ones(k) / k, mode='valid')
        ax1.plot(t[k - 1:], smooth, label=f'{condition} ({k}-trial mean)')
        mated = [(r.trial, r.actions_sender) for r in rs if not r.truncated]
        if mated:
            tr, act = zip(*mated)
            ax2.plot(tr, act, '.', alpha=0.4, label=condition)
    ax1.set(xlabel='learning time of the sender (s)', ylabel='reward per trial',
            title='Reward per trial (node graph, one run)')
    ax2.set(xlabel='trial', ylabel='actions per mating (sender)', yscale='log',
            title='Actions per mating')
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path = out / 'graph_learning.png'
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


if __name__ == '__main__':
    sys.exit(main())
