#!/usr/bin/env python3
"""Markdown tables of a sweep's table.csv, for docs/study.md.

    python studies/sensitivity/summarize.py runs/sensitivity [--top 12]
    python studies/sensitivity/summarize.py runs/factorial --grid

Prints: the cost of the study (sweep.json); per claim, in how many cells it reproduces, does
not, or is inconclusive; the cells ranked by C1 (macros - no macros, mean sender reward over
the last 100 trials) with both conditions' rewards and actions per mating; with ``--grid``,
every cell of a factorial in one table.
"""
import argparse
import csv
import json
from collections import Counter
from pathlib import Path

CLAIMS = ('C1', 'M1', 'M2', 'M3', 'M4', 'M5', 'N1', 'N2', 'N3', 'N4', 'S1')
VERDICTS = ('reproduces', 'inconclusive', 'does not reproduce')


def read(out: Path) -> dict:
    """{cell: {condition: row}} of a sweep's table."""
    cells = {}
    with open(out / 'table.csv', newline='') as f:
        for row in csv.DictReader(f):
            cells.setdefault(row['cell'], {})[row['condition']] = row
    return cells


def num(x: str, fmt: str = '.3f') -> str:
    return format(float(x), fmt) if x not in ('', None) else '–'


def ci(row: dict, claim: str, fmt: str = '.3f') -> str:
    if row.get(claim, '') == '':
        return '–'
    return (f'{num(row[claim], fmt)} [{num(row[claim + "_low"], fmt)}, '
            f'{num(row[claim + "_high"], fmt)}]')


def cost(out: Path) -> str:
    meta = json.loads((out / 'sweep.json').read_text())
    return (f'{meta["cells"]} cells x 2 conditions x {meta["runs"]} experiments x '
            f'{meta["trials"]} trials: {meta["steps"] / 1e6:.0f} M control steps in '
            f'{meta["worker_seconds"]:.0f} worker-seconds = '
            f'{meta["steps_per_worker_second"] / 1e3:.0f} k steps/s per worker '
            f'({meta["real_time_factor_per_worker"]:.0f}x real time per worker)')


def claim_counts(cells: dict) -> list:
    lines = ['| claim | condition | ' + ' | '.join(VERDICTS) + ' |',
             '|---|---|' + '---|' * len(VERDICTS)]
    for claim in CLAIMS:
        for condition in ('macros', 'no_macros'):
            counts = Counter(rows[condition][claim + '_verdict'] for rows in cells.values()
                             if rows.get(condition, {}).get(claim + '_verdict'))
            if claim == 'C1' and condition == 'no_macros':
                continue                  # one verdict per cell, on both rows
            if counts:
                who = 'both' if claim == 'C1' else condition
                lines.append(f'| {claim} | {who} | ' + ' | '.join(
                    str(counts.get(v, 0)) for v in VERDICTS) + ' |')
    return lines


def ranked(cells: dict, top: int) -> list:
    lines = ['| cell | C1 [95 % CI] | verdict | reward macros | reward no macros | '
             'actions/mating no macros (N3) | N2 slope no macros | fails as the paper |',
             '|---|---|---|---|---|---|---|---|']
    order = sorted(cells, key=lambda c: -float(cells[c]['macros']['C1']))
    shown = order[:top] + (['...'] if len(order) > 2 * top else []) + order[-top:] \
        if len(order) > 2 * top else order
    for name in shown:
        if name == '...':
            lines.append('| … | | | | | | | |')
            continue
        m, n = cells[name]['macros'], cells[name]['no_macros']
        lines.append(f'| {name} | {ci(m, "C1")} | {m["C1_verdict"]} | '
                     f'{num(m["reward_last_100"])} | {num(n["reward_last_100"])} | '
                     f'{num(n["N3"], ".0f")} | {num(n["N2"])} | '
                     f'{"yes" if n["fails_as_in_the_paper"] == "1" else "no"} |')
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('out', type=Path, help='the sweep folder (table.csv, sweep.json)')
    p.add_argument('--top', type=int, default=12, help='cells shown at each end (12)')
    p.add_argument('--grid', action='store_true', help='every cell, in spec order')
    args = p.parse_args()
    cells = read(args.out)
    print(cost(args.out), '\n')
    print('\n'.join(claim_counts(cells)), '\n')
    print('\n'.join(ranked(cells, len(cells) if args.grid else args.top)))


if __name__ == '__main__':
    main()
