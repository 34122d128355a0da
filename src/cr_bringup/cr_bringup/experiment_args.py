"""The experiment launcher's command line (cr_bringup.experiment): every argument checked
before anything starts, a refusal one line on stderr and exit code 2.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

from cr_bringup.foxglove_bridge import DEFAULT_PORT
from cr_bringup.graph import MODES
from cr_common.processes import check_rt_priority, RT_PRIORITIES
from cr_common.robots import REAL_TIME_FACTORS
from cr_sim.simulator import MAX_EXPERIMENT, MAX_SEED, MAX_TRIALS
from cr_study import results as results_mod
from cr_study.batch import CONDITIONS

#: The most restarts of a node --max-restarts takes.
MAX_RESTARTS = 10 ** 6
DESCRIPTION = ('experiment: start the whole graph as separate processes, run N trials, '
               'summarize, shut down.')


class _Parser(argparse.ArgumentParser):
    """argparse, with a refused argument said in one line (exit code 2)."""

    def error(self, message):
        self.exit(2, f'{self.prog}: {message} (--help for the usage)\n')


def parse_args(argv=None):
    p = _Parser(prog='experiment', description=DESCRIPTION)
    p.add_argument('--trials', type=_integer(1, MAX_TRIALS), default=300,
                   help='trials per condition (300)')
    p.add_argument('--seed', type=_integer(0, MAX_SEED), default=0, help="the study's seed (0)")
    p.add_argument('--experiment', type=_integer(0, MAX_EXPERIMENT), default=0,
                   help='the experiment of the study: (seed, experiment) address the draws (0)')
    p.add_argument('--conditions', nargs='+', choices=list(CONDITIONS),
                   default=list(CONDITIONS), help='which conditions, in order (both)')
    p.add_argument('--mode', choices=MODES, default='lockstep',
                   help='lockstep (default) or realtime')
    p.add_argument('--real-time-factor', type=_real(*REAL_TIME_FACTORS), default=1.0,
                   metavar='K',
                   help="realtime: the graph's clock runs K times faster than the wall (1)")
    p.add_argument('--config', metavar='FILE', default=None,
                   help='the configuration of the world and the learners (YAML, cr_sim.config)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='override one configuration value, e.g. --set control.delay=0.24')
    p.add_argument('--profile', choices=('simulation', 'hardware'), default=None,
                   help='start from the simulation (default) or the hardware-like values')
    p.add_argument('--out', type=Path, default=None,
                   help='run folder (runs/graph__<conditions>__seed<seed>__<time>)')
    p.add_argument('--no-record', action='store_true',
                   help='do not record (default: each condition to <out>/<condition>/bag)')
    p.add_argument('--record-topics', nargs='+', default=[], metavar='TOPIC',
                   help='topics to record (exact names; default: every topic)')
    p.add_argument('--foxglove', type=_integer(1, 65535), nargs='?', const=DEFAULT_PORT,
                   default=None, metavar='PORT', help='serve the live view to Foxglove on this '
                   f'port of localhost ({DEFAULT_PORT} when no port is given)')
    p.add_argument('--timeout', type=_real(0.0, math.inf), default=0.0,
                   help='s per condition (0 = none)')
    p.add_argument('--max-restarts', type=_integer(0, MAX_RESTARTS), default=None, metavar='N',
                   help='a node that dies is started again, at most N times (5; 0 = never; '
                        'with --composed: 0)')
    p.add_argument('--composed', action='store_true',
                   help='every node in one process, as a component container (faster; a node '
                        'that dies ends the run: no supervision)')
    p.add_argument('--rt-priority', type=_integer(*RT_PRIORITIES), default=0, metavar='P',
                   help='run every node under the real-time scheduler SCHED_FIFO at priority '
                        'P, ahead of the rest of the machine (root or ulimit -r >= P; '
                        '0 = the normal scheduler, default)')
    p.add_argument('--params-file', type=Path, default=None, help='parameter YAML')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--isolated-domain', action='store_true',
                   help='claim a free ROS_DOMAIN_ID with localhost-only discovery instead of '
                        "the environment's (default: ROS_DOMAIN_ID and "
                        "ROS_AUTOMATIC_DISCOVERY_RANGE as set, else ROS's defaults)")
    p.add_argument('--fault', action='append', default=[], metavar='[TOPIC:]SPEC',
                   help='message faults, e.g. drop=0.05 (every topic a node reads) or '
                        '/cr1/cmd_vel:drop=0.2,delay=0.01,jitter=0.01,duplicate=0.05')
    p.add_argument('--fault-seed', type=_integer(0, MAX_SEED), default=0,
                   help='seed of the fault draws (0)')
    p.add_argument('--retransmit-after', type=_real(0.01, 60.0), default=None, metavar='S',
                   help='s of wall time before an open step is sent again (simulator: 0.5)')
    args = p.parse_args(argv)
    if args.composed and args.max_restarts:
        p.error('--composed runs every node in one process: supervision (--max-restarts) '
                'restarts one node at a time')
    if args.max_restarts is None:
        args.max_restarts = 0 if args.composed else 5
    try:
        check_rt_priority(args.rt_priority)
    except ValueError as err:
        p.error(str(err))
    if args.out is None:
        args.out = Path('runs') / results_mod.run_name('graph', args.conditions, args.seed)
    return args


def _integer(lo: int, hi: int):
    """An argparse type: an integer in [lo, hi]."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f'must be an integer in [{lo}, {hi}], got '
                                             f'{text!r}') from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f'must be an integer in [{lo}, {hi}], got {v}')
        return v
    parse.__name__ = 'integer'
    return parse


def _real(lo: float, hi: float):
    """An argparse type: a finite number in [lo, hi]."""
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and lo <= v <= hi):
            raise argparse.ArgumentTypeError(f'must be a finite number in [{lo}, {hi}], got '
                                             f'{text!r}')
        return v
    parse.__name__ = 'number'
    return parse


def check_params_file(path: Path) -> None:
    """Check ``path`` as a ROS 2 parameter file, read as the nodes read it (ValueError)."""
    from rclpy.parameter import parameter_dict_from_yaml_file
    import yaml
    try:
        parameter_dict_from_yaml_file(str(path))
    except OSError as err:
        raise ValueError(f'{path}: {err.strerror or err}') from None
    except yaml.YAMLError as err:
        raise ValueError(f'{path}: not valid YAML: {" ".join(str(err).split())}') from None
    except (RuntimeError, TypeError, AttributeError, ValueError) as err:
        raise ValueError(f'{path}: not a ROS 2 parameter file (node: ros__parameters: ...): '
                         f'{" ".join(str(err).split()) or type(err).__name__}') from None
