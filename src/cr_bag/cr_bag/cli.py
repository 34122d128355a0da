"""cr_bag: inspect, analyse, repair and render recorded bags, without the graph (no rclpy).

    cr_bag info BAG                 # like `ros2 bag info`, plus chunks, run info, damage
    cr_bag analyze BAG... --out DIR # the results (trials.csv, summary.json, figures) of bags
    cr_bag reindex BAG              # rebuild a bag whose recorder died, or that is damaged
    cr_bag render BAG [--trials A-B] --out FILE.mp4   # trial videos (or --png DIR)

``info`` checks every chunk: a damaged bag is flagged, with what is lost (exit status 1).
``reindex`` keeps every intact chunk, reports what it could not keep, and replaces the bag
only once the rebuilt copy reads back whole (``cr_bag.reindex``). ``analyze`` writes the run
folder of bags (``cr_bag.analysis``); ``render`` draws trials (``cr_bag.render``).

A thin shell: errors are one line on stderr and exit status 1 (2 for bad arguments).
"""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from cr_bag.analysis import analyze
from cr_bag.info import format_info
from cr_bag.reader import open_bag
from cr_bag.reindex import Reindexer
from cr_bag.schema import BagError, StorageOptions


def _print_analysis(summary: dict) -> None:
    if summary['run'].get('kind') == 'colony_bags':
        final = summary['final']
        print(f"{summary['run']['colonies']} colony bag(s): last report windows' mean "
              f"population {final['population']['mean']}, energy {final['energy']['mean']}, "
              f"matings per robot-hour {final['matings_per_robot_hour']['mean']}")
    for name, stats in summary.get('conditions', {}).items():
        reward = stats['reward_all_trials']['mean']
        print(f'{name}: {stats["runs"]} run(s), {stats["trials"]} trials, '
              f'{stats["mated_trials"]} mated, mean sender reward per trial '
              f'{"n/a" if reward is None else f"{reward:.3f}"}')
    for key, path in summary['files'].items():
        print(f'  {key}: {path}')


def _render(args) -> None:
    from cr_bag import render  # OpenCV and the world's geometry: only for this command
    if args.png:
        written = render.render_pngs(args.bag, args.png, args.trials)
        print(f'wrote {len(written)} trajectory pictures in {args.png}')
    else:
        done = render.render_video(args.bag, args.out, args.trials, args.fps)
        trials = done['trials']
        print(f'wrote {done["out"]}: {done["frames"]} frames of {done["size"][0]}x'
              f'{done["size"][1]} at {done["fps"]:g} fps, trials {trials[0]}-{trials[-1]}')


def _trial_range(text):
    """The argparse type of --trials: (A, B)."""
    from cr_bag.render import parse_trials
    try:
        return parse_trials(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog='cr_bag', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)
    p = sub.add_parser('info', help="what a bag holds, like 'ros2 bag info'")
    p.add_argument('bag')
    p = sub.add_parser('analyze', help='the results (trials.csv, summary.json, figures) of bags')
    p.add_argument('bags', nargs='+', metavar='BAG')
    p.add_argument('--out', required=True, help='output directory')
    p.add_argument('--sender', default='/cr1', help='namespace of the sender (default /cr1)')
    p.add_argument('--receiver', default='/cr2', help='namespace of the receiver (/cr2)')
    p.add_argument('--no-plots', action='store_true', help='only trials.csv and summary.json')
    p = sub.add_parser('reindex', help='rebuild a bag that was not closed, or is damaged')
    p.add_argument('bag')
    p = sub.add_parser('render', help='trial videos (mp4) or trajectory pictures (--png)')
    p.add_argument('bag')
    p.add_argument('--trials', metavar='A-B', type=_trial_range,
                   help='trials A to B (from 0; default all), or A')
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument('--out', metavar='FILE.mp4', help='the video to write')
    out.add_argument('--png', metavar='DIR', help='one trajectory picture per trial, in DIR')
    p.add_argument('--fps', type=float, default=10.0,
                   help='video frames per second; one frame is one 200 ms step (default 10)')
    args = parser.parse_args(argv)
    try:
        if args.command == 'info':
            info = open_bag(args.bag).get_metadata(verify=True)
            print(format_info(info))
            return 1 if info.damaged else 0
        if args.command == 'analyze':
            _print_analysis(analyze(args.bags, args.out, args.sender, args.receiver,
                                    plots=not args.no_plots))
        elif args.command == 'reindex':
            print('\n'.join(Reindexer().reindex(StorageOptions(args.bag)).lines()))
        else:
            _render(args)
    except BagError as err:
        print(f'cr_bag: error: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    return 0


if __name__ == '__main__':
    sys.exit(main())
