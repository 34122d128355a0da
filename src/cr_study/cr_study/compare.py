"""compare: does a run folder of the node graph hold the batch engine's trials for its seed?

    python -m cr_study.compare runs/graph__macros+no_macros__seed0__<time>

For each condition of the run's ``trials.csv`` it runs the batch engine (rendered vision, the
path the graph's vision nodes take) for the same seed, experiment and number of trials and
compares every field of every trial record. Exit 0 when all are identical, 1 (naming the
first differing trial and field) otherwise, 2 for a folder without trials.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from typing import Optional, Sequence

import numpy as np

from cr_sim.config import Config, load
from cr_sim.trial import run_trials

from .batch import BatchSettings
from .results import read_trials


def differences(condition: str, seed: int, experiment: int, records: np.ndarray,
                config: Config) -> list:
    """(trial, field) of every difference between ``records`` (T,) and the batch engine."""
    settings = BatchSettings(vision='rendered', config=config)
    batch = run_trials(settings.task(), settings.learners(condition), seed, [experiment],
                       len(records))[0]
    out = []
    for t, (a, b) in enumerate(zip(records, batch)):
        for field in records.dtype.names:
            x, y = np.asarray(a[field]), np.asarray(b[field])
            same = np.allclose(x, y, rtol=0, atol=1e-6) if x.dtype.kind == 'f' \
                else np.array_equal(x, y)
            if not same:
                out.append((t, field, x.tolist(), y.tolist()))
    return out


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(prog='compare', description=__doc__.split('\n')[0])
    p.add_argument('run', help='a run folder with trials.csv')
    args = p.parse_args(argv)
    path = os.path.join(args.run, 'trials.csv')
    summary = os.path.join(args.run, 'summary.json')
    if not (os.path.isfile(path) and os.path.isfile(summary)):
        print(f'compare: {args.run}: no trials.csv and summary.json', file=sys.stderr)
        return 2
    with open(summary) as f:
        config = load(data=json.load(f)['run'].get('config'))
    code = 0
    for condition, (seed, experiments, records) in read_trials(path).items():
        for experiment, rows in zip(experiments, records):
            diff = differences(condition, seed, experiment, rows, config)
            if diff:
                t, field, graph, batch = diff[0]
                print(f'compare: {condition}, seed {seed}, experiment {experiment}: '
                      f'{len(diff)} difference(s); first: trial {t} {field}: run {graph}, '
                      f'batch engine {batch}')
                code = 1
            else:
                print(f'compare: {condition}, seed {seed}, experiment {experiment}: all '
                      f'{len(rows)} trials identical to the batch engine\'s')
    return code


if __name__ == '__main__':
    sys.exit(main())
