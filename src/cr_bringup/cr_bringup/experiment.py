"""experiment: start the whole graph as separate processes, run N trials, summarize, shut down.

    ros2 run cr_bringup experiment --trials 300            # with macros, then without
    python -m cr_bringup.experiment --trials 100 --conditions macros --seed 3

For each condition it starts the simulator and, per robot namespace, vision, learner, wheels
and ir_link (the processes of :func:`cr_bringup.graph.graph_nodes`; the two ir_links share a
new key, so their IR frames are authenticated), and the recorder (unless ``--no-record``).
Like every ROS 2 node and tool, it uses ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE``
from the environment (ROS's defaults when unset: domain 0, discovery on the subnet), so
``ros2 node list``, Foxglove or rviz in the same domain see the graph; ``--isolated-domain``
instead claims a domain id no other run on this machine holds, with localhost-only discovery
(cr_common.processes.claim_domain_id). The recorder writes every topic (or those of
``--record-topics``) to the MCAP bag ``<run>/<condition>/bag``; the first trial starts only
once it has subscribed, so the bag holds every step. An existing bag is never overwritten:
the launcher refuses before it starts anything. It follows ``/trial_event`` and both learners'
books with a progress bar, and when the simulator has run the trials it stops every process
(SIGINT, then SIGTERM, then SIGKILL: no orphans). Ctrl-C stops them the same way.
``--foxglove [PORT]`` adds the live view: a Foxglove WebSocket server on localhost (port 8765
by default) to connect the Foxglove app to, with the layout ``config/foxglove_layout.json``.

Supervision (``--max-restarts``, default 5 per node; 0 = none): a node that dies is started
again and the graph goes on with the trial it was in, placed again from its start
(:mod:`cr_bringup.graph_run`): learners from their checkpoint, the simulator from its state
file, the recorder in the next file of the same bag. Restarts and trials placed again are
printed and kept in ``summary.json`` (``supervision``). ``--composed`` runs every node in one
process instead (cr_bringup.container: the same nodes, topics and parameters, about twice the
steps per second on 2 cores); a node that dies there ends the run, so it has no supervision.

Every stop keeps every finished trial. Ctrl-C (SIGINT), SIGTERM (``timeout``, systemd), a
node that fails for good, ``--timeout`` and a full disk all stop every node the same way
(SIGINT, then SIGTERM, then SIGKILL; further signals meanwhile are ignored, so the stop is
never cut short), leave the bag closed and readable (a bag whose recorder died is sealed:
``cr_bag.segments.close_bag``) and write the results of the finished trials; a failure names
its cause in one line (``simulator exited with code -9 (SIGKILL)``, ``... No space left on
device``), also in ``summary.json`` (``stop``).

The run folder (``--out``, default ``runs/graph__<conditions>__seed<seed>__<time>``) holds the
results in the one schema of ``cr_study.results`` (``trials.csv``, ``summary.json``, the
figures), then per condition the bag, the nodes' logs, parameters and checkpoints.

``--fault [TOPIC:]drop=P,delay=S,jitter=S,duplicate=P`` (repeatable) puts message faults on
every topic a node reads (or on one, ``/cr1/cmd_vel:drop=0.2``), through a fault proxy
(:mod:`cr_common.faults`); the lockstep graph retransmits what is lost (``--retransmit-after``)
and gives the same trials as without faults.

Everything is checked before anything starts, each refusal one line on stderr and exit
code 2: the arguments (a number outside what the nodes take: ``--trials`` in [1, 10^9],
``--seed``, ``--experiment``, ``--real-time-factor``, ``--timeout``, ``--fault-seed``,
``--retransmit-after``, ``--max-restarts``, ``--foxglove``; a ``--fault`` that does not
parse), the configuration, the ``--params-file`` (read as the nodes would read it), and the
ROS domain (a ``ROS_DOMAIN_ID`` that is not one; with ``--isolated-domain``, an id given in
``CR_ROS_DOMAIN_ID`` that another run holds).

Exit codes:

===  =====================================================================================
0    every trial ran and every node stopped cleanly (restarted nodes included)
1    a node failed and could not be restarted (or did not stop cleanly), or a bag exists
2    the configuration or the command line is refused (nothing was started)
3    ``--timeout`` reached
4    a full disk (``No space left on device``)
130  SIGINT (Ctrl-C)
143  SIGTERM
===  =====================================================================================
"""
from __future__ import annotations

import contextlib
import errno
import json
import os
from pathlib import Path
import signal
import sys
import time
from typing import Optional
import warnings

from cr_bag.info import bag_files_in, format_summary
from cr_bag.reader import open_bag
from cr_bag.schema import BagError
from cr_bag.segments import close_bag
from cr_bringup.experiment_args import check_params_file, parse_args
from cr_bringup.foxglove_layout import LAYOUT_FILE
from cr_bringup.graph import config_file, faultable_topics, graph_nodes
from cr_bringup.graph_run import GraphRun, NO_SPACE, NodeFailed, TimedOut
from cr_common.faults import parse_faults
from cr_common.processes import claim_domain_id, DomainBusy, parse_domain_id
from cr_sim.config import Config, load
from cr_sim.trial import TRIAL_DTYPE
from cr_study import results as results_mod
import numpy as np

USE_MACROS = {'macros': True, 'no_macros': False}
#: Exit codes (module doc), by the kind of stop.
EXIT = {'completed': 0, 'node_failed': 1, 'configuration': 2, 'timeout': 3, 'no_space': 4,
        'SIGINT': 130, 'SIGTERM': 143}


class BagExists(RuntimeError):
    """A condition's bag directory already holds a bag."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM reached the launcher (``signum``)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class RunStopped(RuntimeError):
    """A condition's run ended before all its trials: ``kind`` (a key of :data:`EXIT`),
    ``cause`` (one line) and the ``records`` (1, T) of the trials that did finish.
    """

    def __init__(self, kind: str, cause: str, records: np.ndarray, detail: str = ''):
        super().__init__(cause)
        self.kind, self.cause, self.records, self.detail = kind, cause, records, detail


class StopSignals:
    """SIGINT and SIGTERM, noted by the handler and raised as :class:`Interrupted` by
    :meth:`check`, which the graph's spin loops call (GraphRun ``interrupt``): an exception
    raised in the handler itself could land anywhere -- in a logging lock's at-fork hook it
    is only printed and lost. Only the first signal counts; a later one (or one while
    :meth:`deferred` holds) is only noted, so stopping the nodes is never cut short.
    """

    def __init__(self):
        self.signum = None
        self._raising = True
        self._previous = {}

    def install(self) -> 'StopSignals':
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def uninstall(self) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def _on_signal(self, signum, frame):
        if self.signum is None:
            self.signum = signum
            return
        print(f'experiment: {signal.Signals(signum).name}: stopping the nodes already',
              file=sys.stderr, flush=True)

    @contextlib.contextmanager
    def deferred(self):
        """A signal within is noted, not raised (the caller checks :attr:`signum` after)."""
        raising, self._raising = self._raising, False
        try:
            yield
        finally:
            self._raising = raising

    def check(self) -> None:
        """Raise Interrupted if a signal was noted (not while :meth:`deferred` holds)."""
        if self.signum is not None and self._raising:
            raise Interrupted(self.signum)


#: The launcher's stop signals (run_condition defers them while it stops the nodes).
STOP = StopSignals()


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
                  config: Optional[Config] = None, experiment: int = 0, on_record=None,
                  problems: Optional[list] = None, real_time_factor: float = 1.0,
                  max_restarts: int = 0, report: Optional[dict] = None,
                  faults=None, fault_seed: int = 0,
                  retransmit_after: Optional[float] = None,
                  foxglove_port: Optional[int] = None, composed: bool = False,
                  rt_priority: int = 0) -> np.ndarray:
    """Run one condition's graph until ``trials`` trials have ended: its records (1, T).

    ``record``: to :func:`bag_dir` (``record_topics``: exact names, empty = all); an existing
    bag raises BagExists before anything starts. ``timeout`` (s, 0 = none) bounds the whole
    run. ``max_restarts``: per node (supervision, cr_bringup.graph_run). Any stop before the
    end -- a node that failed for good, the timeout, SIGINT/SIGTERM (:class:`Interrupted`,
    with :data:`STOP` installed) -- stops every node, closes the bag and raises
    :class:`RunStopped` with the finished trials. A node that did not stop cleanly *after*
    the run completed is appended to ``problems`` when it is given (the results stand), else
    raises NodeFailed. ``report`` gets the restarts, the trials placed again and the bag.
    ``faults``, ``fault_seed``, ``retransmit_after``: as :func:`cr_bringup.graph.graph_nodes`.
    ``foxglove_port``: the live view's port (None: no live view). ``composed``: every node in
    one process (cr_bringup.container; no supervision). ``rt_priority``: every node under
    SCHED_FIFO at this priority (0: the normal scheduler; cr_common.processes).
    """
    if record:
        check_no_bag(out, [condition])
    run_dir = out / condition
    run_info = {'condition': condition, 'seed': seed, 'experiment': experiment,
                'trials': trials, 'mode': mode}
    specs = graph_nodes(seed=seed, experiment=experiment, trials=trials, mode=mode,
                        use_macros=USE_MACROS[condition], config=config, run_dir=run_dir,
                        record=record, record_topics=record_topics, run_info=run_info,
                        observers=1, real_time_factor=real_time_factor, faults=faults,
                        fault_seed=fault_seed, retransmit_after=retransmit_after,
                        foxglove_port=foxglove_port)
    bar = _progress_bar(trials, condition, progress)

    def on_trial(record):
        bar.update(1)
        bar.set_postfix(reward=f'{record["reward"][0]:+.0f}',
                        actions=int(record['learning_steps'][0]))
        if on_record is not None:
            on_record(record)

    run = None
    stop = None
    try:
        STOP.check()
        run = GraphRun(specs, run_dir, params_file, on_record=on_trial,
                       max_restarts=max_restarts, interrupt=STOP.check, composed=composed,
                       rt_priority=rt_priority)
        run.wait_finished(timeout)
    except TimedOut as err:
        stop = ('timeout', err.cause, '')
    except NodeFailed as err:
        stop = ('no_space' if NO_SPACE in str(err) else 'node_failed', err.cause, str(err))
    except Interrupted as err:
        stop = (signal.Signals(err.signum).name, f'{signal.Signals(err.signum).name} '
                f'received', '')
    finally:
        with STOP.deferred():
            bar.close()
            if run is not None:
                if stop is not None:
                    run.drain()
                try:
                    run.close(check=stop is None)
                except NodeFailed as err:
                    if problems is None:
                        raise
                    problems.append(f'{condition}: {err.cause}')
                    print(f'experiment: WARNING: {condition}: the run completed, but '
                          f'{err.cause}', file=sys.stderr)
            if record:
                bag_note = _close_bag(bag_dir(out, condition))
                if report is not None:
                    report['bag'] = bag_note
    records = run.record_array() if run is not None else np.zeros((1, 0), TRIAL_DTYPE)
    if report is not None and run is not None:
        # the simulator's last /diagnostics: its counters, and in realtime its command timing
        report.update(restarts=list(run.restarts), replaced=run.replaced,
                      trials_finished=int(records.shape[1]),
                      simulator=dict(run.diagnostics.get('/simulator', {})))
    if stop is not None:
        raise RunStopped(stop[0], stop[1], records, stop[2])
    if records.shape[1] < trials:
        raise RunStopped('node_failed', f'the simulator ended after {records.shape[1]} of '
                         f'{trials} trials', records)
    return records


def _close_bag(path: Path) -> str:
    """Close a bag whose recorder died (seal it, write metadata.yaml); what happened."""
    if not bag_files_in(path) or (path / 'metadata.yaml').is_file():
        return 'closed' if bag_files_in(path) else 'none'
    try:
        close_bag(path)
        return 'sealed after its recorder died'
    except (OSError, BagError) as err:
        print(f'experiment: the bag {path} could not be closed: {err}; '
              f'`cr_bag reindex {path}` recovers it', file=sys.stderr)
        return f'not closed: {err}'


def _progress_bar(total: int, condition: str, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, desc=f'{condition:>9}', unit='trial', disable=not enabled,
                dynamic_ncols=True, file=sys.stderr)


def print_summary(summary: dict) -> None:
    """The sender's reward, actions per mating and learning time per condition."""
    rows = (('trials', 'trials'), ('mated trials', 'mated_trials'),
            ('truncated trials', 'truncated_trials'), ('reward, all trials', 'reward_all_trials'),
            ('reward, last 50', 'reward_last_50'),
            ('actions per mating, last 100', 'actions_per_mating_last_100'),
            ('learning time (s)', 'total_learning_time_s'))
    conditions = list(summary['conditions'])
    print('\n' + f'{"sender":<32}' + ''.join(f'{c:>14}' for c in conditions))
    for label, key in rows:
        cells = []
        for c in conditions:
            v = summary['conditions'][c][key]
            v = v['mean'] if isinstance(v, dict) else v
            cells.append(f'{v:>14.2f}' if isinstance(v, float) else f'{v!s:>14}')
        print(f'{label:<32}' + ''.join(cells))


def domain_text() -> str:
    """The ROS domain and discovery range the graph runs in, as the environment sets them."""
    domain = os.environ.get('ROS_DOMAIN_ID') or '0 (unset)'
    scope = os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') or 'SUBNET (unset)'
    return f'ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE={scope}'


def main(argv=None) -> int:
    args = parse_args(argv)
    sets = ([f'profile={args.profile}'] if args.profile else []) + list(args.set)
    try:                 # everything checked before anything starts
        config = load(args.config, sets)
        faults = parse_faults(args.fault, faultable_topics())
        graph_nodes(seed=args.seed, experiment=args.experiment, trials=args.trials,
                    mode=args.mode, config=config, real_time_factor=args.real_time_factor,
                    faults=faults, fault_seed=args.fault_seed,
                    retransmit_after=args.retransmit_after)
    except ValueError as err:
        print(f'experiment: configuration: {err}', file=sys.stderr)
        return EXIT['configuration']
    if args.params_file is not None:
        try:
            check_params_file(args.params_file)
        except ValueError as err:
            print(f'experiment: --params-file {err}', file=sys.stderr)
            return EXIT['configuration']
    try:
        if args.isolated_domain:
            _domain, _lock = claim_domain_id()
        else:
            parse_domain_id(os.environ.get('ROS_DOMAIN_ID') or '0')
    except (DomainBusy, ValueError) as err:
        print(f'experiment: {err}', file=sys.stderr)
        return EXIT['configuration']
    conditions = ', '.join(args.conditions)
    print(f'experiment: {args.trials} {args.mode} trials per condition ({conditions}), '
          f'seed {args.seed}, experiment {args.experiment}, {domain_text()}, '
          f'output {args.out}', flush=True)
    if args.foxglove is not None:
        print(f'experiment: live view: open Foxglove, connect to ws://localhost:{args.foxglove} '
              f'and load the layout {config_file(LAYOUT_FILE)}', flush=True)
    record = not args.no_record
    if record:
        try:
            check_no_bag(args.out, args.conditions)
        except BagExists as err:
            print(f'experiment: {err}', file=sys.stderr)
            return EXIT['node_failed']
    STOP.install()
    try:
        return _run(args, config, record, faults)
    finally:
        STOP.uninstall()


def _run(args, config: Config, record: bool, faults) -> int:
    runs: dict[str, tuple] = {}
    problems: list[str] = []
    supervision: dict[str, dict] = {}
    stopped = None
    t0 = time.monotonic()
    for condition in args.conditions:
        if STOP.signum is not None:
            name = signal.Signals(STOP.signum).name
            stopped = RunStopped(name, f'{name} received', np.zeros((1, 0), TRIAL_DTYPE))
            break
        tc = time.monotonic()
        report: dict = {}
        supervision[condition] = report
        try:
            records = run_condition(
                condition, args.trials, args.seed, args.mode, args.out, record=record,
                record_topics=args.record_topics, progress=not args.no_progress,
                timeout=args.timeout, params_file=args.params_file,
                config=config, experiment=args.experiment, problems=problems,
                real_time_factor=args.real_time_factor, max_restarts=args.max_restarts,
                report=report, faults=faults, fault_seed=args.fault_seed,
                retransmit_after=args.retransmit_after, foxglove_port=args.foxglove,
                composed=args.composed, rt_priority=args.rt_priority)
        except RunStopped as err:
            stopped, records = err, err.records
        runs[condition] = (args.seed, [args.experiment], records)   # also none finished
        with STOP.deferred():
            steps = int(records['steps'].sum())
            print(f'{condition}: {records.shape[1]} of {args.trials} trials, {steps} steps in '
                  f'{time.monotonic() - tc:.1f} s wall', flush=True)
            if report.get('restarts'):
                print(f'{condition}: {len(report["restarts"])} node restart(s) ('
                      + ', '.join(f'{r["node"]} in trial {r["trial"]}' for r in report['restarts'])
                      + f'), {report["replaced"]} trial(s) placed again', flush=True)
            if record and report.get('bag') not in (None, 'none'):
                try:
                    info = open_bag(bag_dir(args.out, condition)).get_metadata()
                    print(f'{condition}: bag {format_summary(info)}', flush=True)
                    # the recorder's check that every publisher it recorded was of this run
                    foreign = json.loads(info.custom_data.get('foreign_publishers') or '[]')
                    report['foreign_publishers'] = foreign
                    if foreign:
                        print(f'{condition}: the bag may hold messages from outside this run: '
                              f'{len(foreign)} publisher(s) of other enclaves ('
                              + ', '.join(sorted({f['node'] for f in foreign})) + ')',
                              file=sys.stderr)
                except BagError as err:
                    print(f'{condition}: bag unreadable: {err}', file=sys.stderr)
        if stopped is not None:
            break
    with STOP.deferred():
        code = _report(args, config, runs, supervision, stopped, problems)
        print(f'total {time.monotonic() - t0:.1f} s')
    return code


def _report(args, config, runs, supervision, stopped, problems) -> int:
    """Write the results of the finished trials; print why the run stopped; the exit code."""
    code = EXIT['completed']
    stop = {'kind': 'completed', 'cause': ''}
    if stopped is not None:
        code = EXIT[stopped.kind]
        stop = {'kind': stopped.kind, 'cause': stopped.cause}
        if stopped.kind in ('SIGINT', 'SIGTERM'):
            print(f'experiment: interrupted ({stopped.cause}); every node was stopped',
                  file=sys.stderr)
        else:
            print(f'experiment: FAILED: {stopped.cause}', file=sys.stderr)
            detail = stopped.detail.split('\n', 1)[1:] if stopped.detail else []
            if detail and detail[0].strip():
                print(detail[0], file=sys.stderr)
    if runs:
        run = {'kind': 'graph', 'seed': args.seed, 'experiments': [args.experiment],
               'settings': {k: str(v) for k, v in vars(args).items()},
               'config': config.to_dict()}
        extra = {'stop': stop, 'supervision': supervision}
        summary = None
        for plots in (True, False):        # a full disk: the tables without the figures
            try:
                with warnings.catch_warnings():    # statistics of no trial: NaN, not noise
                    if not any(r[2].shape[1] for r in runs.values()):
                        warnings.simplefilter('ignore', RuntimeWarning)
                    summary = results_mod.write_run(str(args.out), runs, run, n_boot=200,
                                                    extra=extra, plots=plots)
                break
            except OSError as err:
                print(f'experiment: the results could not be written to {args.out}'
                      f'{"" if plots else " (without figures)"}: {err}', file=sys.stderr)
                failure = err
        if summary is not None:
            print_summary(summary)
            print('\nwritten: ' + ', '.join(str(p) for p in summary['files'].values()))
        else:
            code = code or EXIT['no_space' if failure.errno == errno.ENOSPC
                                else 'node_failed']
    elif stopped is not None:
        print('experiment: no trial finished; nothing to write', file=sys.stderr)
    if problems and code == 0:
        print(f'experiment: {len(problems)} node(s) did not stop cleanly (see above): exit 1',
              file=sys.stderr)
        code = EXIT['node_failed']
    return code


if __name__ == '__main__':
    sys.exit(main())
