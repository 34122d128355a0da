"""``reproduce``: run the paper's simulation experiments and compare with its claims.

    reproduce --runs 50 --trials 300 --out DIR      # the defaults reproduce the paper
    python -m cr_study.reproduce --runs 4 --trials 100 --out /tmp/r --workers 2

The run folder (``cr_study.results``) defaults to runs/batch__<conditions>__seed<seed>__<time>.

Prints a progress bar (stderr), then a summary table per condition, the claims table and the
paths of the files written (``trials.csv``, ``summary.json``, three PNG figures). Bad
arguments exit with status 2 and an argparse message.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from typing import Optional, Sequence

from cr_sim.config import load
from cr_sim.trial import VISION_MODES

from .batch import BatchSettings, CONDITIONS, run_batch
from .results import run_name


def _non_negative(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
    if v < 0:
        raise argparse.ArgumentTypeError(f'must be >= 0, got {v}')
    return v


def _positive(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer, got {text!r}') from None
    if v < 1:
        raise argparse.ArgumentTypeError(f'must be >= 1, got {v}')
    return v


def _conditions(text: str) -> list[str]:
    out = [c.strip() for c in text.split(',') if c.strip()]
    bad = [c for c in out if c not in CONDITIONS]
    if bad or not out:
        raise argparse.ArgumentTypeError(
            f'unknown condition(s) {bad or text!r}; choose from {", ".join(CONDITIONS)}')
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog='reproduce',
        description='Reproduce the simulation results of Elfwing et al. (IROS 2004): '
                    'E seeded experiments of T mating trials, with and without macro actions.')
    p.add_argument('--runs', type=_positive, default=50,
                   help='independent experiments per condition (default 50, as the paper)')
    p.add_argument('--trials', type=_positive, default=300,
                   help="trials per experiment (default 300, as the paper's figures)")
    p.add_argument('--out', default=None,
                   help='the run folder, created if missing (default '
                        'runs/batch__<conditions>__seed<seed>__<time>)')
    p.add_argument('--workers', type=_non_negative, default=2,
                   help='worker processes (default 2; 0 or 1 = in this process)')
    p.add_argument('--seed', type=_non_negative, default=0,
                   help="the study's seed: experiment e draws from the streams of (seed, e) "
                        '(default 0)')
    p.add_argument('--vision', choices=VISION_MODES, default='analytic',
                   help='analytic blobs (fast, default) or rendered images + OpenCV')
    p.add_argument('--conditions', type=_conditions, nargs='+',
                   default=[list(CONDITIONS)], metavar='COND',
                   help='macros and/or no_macros, comma or space separated (default both)')
    p.add_argument('--max-steps', type=_positive, default=None,
                   help="safety cap of control steps per trial (the configuration's "
                        'trial.max_steps, default 5000); truncated trials are counted and '
                        'reported')
    p.add_argument('--config', metavar='FILE', default=None,
                   help='the configuration of the world and the learners (YAML, cr_sim.config; '
                        'default: our reading of the paper)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override one configuration value, e.g. --set learner.alpha=0.2')
    p.add_argument('--profile', choices=('simulation', 'hardware'), default=None,
                   help='start from the simulation (default) or the hardware-like values')
    p.add_argument('--bootstrap', type=_positive, default=2000,
                   help='bootstrap resamples for the claims CIs (default 2000)')
    p.add_argument('--no-plots', action='store_true', help='do not write the PNG figures')
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def _check_out(parser: argparse.ArgumentParser, out: str) -> str:
    out = os.path.abspath(out)
    if os.path.exists(out) and not os.path.isdir(out):
        parser.error(f'--out {out!r} exists and is not a directory')
    try:
        os.makedirs(out, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix='.write-test-'):
            pass
    except OSError as e:
        parser.error(f'--out {out!r} is not writable: {e.strerror or e}')
    return out


def format_summary(summary: dict) -> str:
    head = ('condition', 'runs', 'trials', 'reward (all)', 'reward (last 50)',
            'actions/mating (last 100)', 'learning time (s)', 'truncated')
    rows = []
    for c, s in summary['conditions'].items():
        def ci(k):
            d = s[k]
            if d['mean'] is None:
                return '-'
            lo, hi = d['ci95']
            if lo is None:
                return f"{d['mean']:.3g}"
            return f"{d['mean']:.3g} [{lo:.3g}, {hi:.3g}]"
        rows.append((c, str(s['runs']), str(s['trials']), ci('reward_all_trials'),
                     ci('reward_last_50'), ci('actions_per_mating_last_100'),
                     ci('total_learning_time_s'),
                     f"{s['truncated_trials']} ({s['experiments_with_truncation']} runs)"))
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines = ['  '.join(h.ljust(w) for h, w in zip(head, widths)),
             '  '.join('-' * w for w in widths)]
    lines += ['  '.join(v.ljust(w) for v, w in zip(r, widths)) for r in rows]
    p = summary['performance']
    lines.append(f"wall {p['wall_seconds']:.1f} s, {p['control_steps']} control steps "
                 f"({p['steps_per_second']:.0f} steps/s): world time {p['world_time_s']:.0f} s "
                 f"= {p['world_time_per_wall_second']:.0f} x real time (sender learning time "
                 f"{p['sender_learning_time_s']:.0f} s = "
                 f"{p['learning_time_per_wall_second']:.0f} x)")
    return '\n'.join(lines)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    conditions = tuple(dict.fromkeys(c for group in args.conditions for c in group))
    sets = list(args.set)
    if args.profile:
        sets.insert(0, f'profile={args.profile}')
    if args.max_steps is not None:
        sets.append(f'trial.max_steps={args.max_steps}')
    try:                             # refused before anything runs or is written
        config = load(args.config, sets)
    except ValueError as err:
        parser.error(f'configuration: {err}')
    out = _check_out(parser, args.out or os.path.join(
        'runs', run_name('batch', conditions, args.seed)))
    settings = BatchSettings(runs=args.runs, trials=args.trials, base_seed=args.seed,
                             conditions=conditions, vision=args.vision, workers=args.workers,
                             config=config)
    changed = config.changed()
    if changed:
        print('reproduce: configuration ' + ', '.join(f'{k}={v}' for k, v in changed.items()),
              flush=True)
    print(f'reproduce: {len(conditions)} condition(s) x {args.runs} runs x {args.trials} '
          f'trials, vision={args.vision}, seed {args.seed}, experiments 0..{args.runs - 1}, '
          f'{args.workers} worker(s)', flush=True)
    res = run_batch(settings, out_dir=out, progress=not args.quiet, plots=not args.no_plots,
                    n_boot=args.bootstrap)
    from .claims import format_table
    print()
    print(format_summary(res.summary))
    print()
    print(format_table(res.claims))
    print()
    print('files written:')
    for path in res.summary['files'].values():
        print(f'  {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
