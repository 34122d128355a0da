"""Every way the experiment launcher stops keeps every finished trial (real processes).

Seven launchers run at once, each in a ROS domain of its own (cr_common.processes), each stopped
another way: SIGTERM (what ``timeout`` and systemd send) after two trials, SIGINT in the
start-up, SIGINT in the first trial (a summary of no trial), ``--timeout`` after 15 s, a
simulator that refuses its parameters, a simulator killed outright with supervision off after
two trials, and a full disk (a small tmpfs mounted as the run folder); the last three (the
timeout, the full disk, SIGINT in the first trial) with every node in one process
(``--composed``), the others in separate processes. Each must leave a
closed, readable bag, a ``trials.csv`` holding the trials the bag holds, a ``summary.json``
saying why the run stopped, the exit code of the module doc, and no node process behind.
"""
from __future__ import annotations

import csv
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from cr_bag.analysis import trial_records
from cr_bag.info import bag_files_in
from cr_bag.reader import open_bag
from cr_bag.schema import BagError
from cr_bringup.experiment import EXIT
from cr_bringup.graph import default_params_file
from cr_bringup.graph_run import processes_of
import pytest
import yaml

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEED = 9          #: short first trials (53, 16, 44 steps)
#: tmpfs size of the full-disk run: the recorder's reserve (cr_bag.writer: a chunk + 1 MiB),
#: the logs and checkpoints, and a few trials of the bag (~110 kB each) fill it
DISK = '2560k'


def bag_trials(path: Path) -> list:
    try:
        return [int(r['trial']) for r in trial_records(open_bag(path))]
    except (BagError, OSError):
        return []


class Launch:
    """One launcher process, and the stop it gets when its simulator has begun ``after``
    trials (both learners' books of the one before are in: the launcher has that trial), or,
    ``after`` a text, when its simulator has logged that text.
    """

    def __init__(self, kind: str, out: Path, *extra: str, stop=None, after: int | str = 1,
                 trials: int = 30, log_dir: Path | None = None, condition: str = 'macros'):
        self.kind, self.out, self.stop, self.after = kind, out, stop, after
        self.condition = condition
        self.composed = '--composed' in extra
        self.stopped = False
        self.log = (log_dir or out.parent) / f'{kind}.log'
        args = [sys.executable, '-m', 'cr_bringup.experiment', '--trials', str(trials),
                '--seed', str(SEED), '--conditions', condition, '--out', str(out),
                '--no-progress', '--isolated-domain', *extra]   # launchers run side by side
        self.proc = subprocess.Popen(args, stdout=open(self.log, 'wb'),
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    def simulator_log(self) -> Path:
        """The simulator's log (composed: the one process's, cr_bringup.graph_run.CONTAINER)."""
        return self.out / self.condition / 'logs' / (
            'container.log' if self.composed else 'simulator.log')

    def due(self) -> bool:
        if self.after == 0:
            return self.simulator_log().exists()
        try:
            text = self.simulator_log().read_text(errors='replace')
        except OSError:
            return False
        return (self.after if isinstance(self.after, str) else f'trial {self.after - 1}: ') \
            in text

    def poll(self) -> bool:
        """Act when it is time; True once the launcher has exited."""
        if self.proc.poll() is not None:
            return True
        if self.stop is not None and not self.stopped and self.due():
            self.stopped = True
            self.stop(self)
        return False

    def result(self) -> dict:
        code = self.proc.wait()
        text = self.log.read_text(errors='replace')
        rows = []
        if (self.out / 'trials.csv').exists():
            with open(self.out / 'trials.csv', newline='') as f:
                rows = [int(r['trial']) for r in csv.DictReader(f)]
        summary = {}
        if (self.out / 'summary.json').exists():
            summary = json.loads((self.out / 'summary.json').read_text())
        path = self.out / self.condition / 'bag'
        closed = None         # no bag (a run stopped in its start-up may have none)
        if bag_files_in(path):
            try:
                closed = open_bag(path).closed
            except BagError:
                closed = False
        return {'code': code, 'log': text, 'rows': rows, 'summary': summary,
                'bag': path, 'bag_trials': bag_trials(path), 'closed': closed,
                'orphans': processes_of(self.out)}


def signal_launcher(sig):
    return lambda launch: launch.proc.send_signal(sig)


def kill_simulator(launch):
    for pid, cmdline in processes_of(launch.out).items():
        if '/cr_sim/simulator' in cmdline:
            os.kill(pid, signal.SIGKILL)


@pytest.fixture(scope='module')
def stops(tmp_path_factory):
    """The six runs, three of them to a finished trial and three stopped in their start-up."""
    root = tmp_path_factory.mktemp('stops')
    bad = yaml.safe_load(default_params_file().read_text())
    bad['/simulator']['ros__parameters']['retransmit_after'] = 1000.0   # range 0.01..60
    (root / 'bad.yaml').write_text(yaml.safe_dump(bad))
    disk = root / 'disk'
    disk.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={DISK}', 'tmpfs',
                              str(disk)], capture_output=True).returncode == 0
    launches = [
        Launch('refused', root / 'refused', '--params-file', str(root / 'bad.yaml')),
        Launch('sigint', root / 'sigint', stop=signal_launcher(signal.SIGINT), after=0),
        # in its first trial, which cannot end: the receiver's IR port hears nothing
        Launch('sigint_in_trial', root / 'sigint_in_trial', '--fault', '/cr2/ir/rx:drop=1',
               '--composed', stop=signal_launcher(signal.SIGINT), after='graph ready',
               condition='no_macros'),
        # 300 trials take minutes even alone on a fast machine: the timeout comes first
        Launch('timeout', root / 'timeout', '--timeout', '15', '--composed', trials=300),
        Launch('sigterm', root / 'sigterm', stop=signal_launcher(signal.SIGTERM), after=2),
        Launch('killed', root / 'killed', '--max-restarts', '0', stop=kill_simulator,
               after=2),
    ]
    if mounted:
        launches.append(Launch('full_disk', disk / 'run', '--composed', trials=300,
                               log_dir=root))
    try:
        end = time.monotonic() + 1200
        while (not all([launch.poll() for launch in launches])  # noqa: C419 (see below)
               and time.monotonic() < end):
            time.sleep(0.2)      # (a list: every launcher is looked at each time)
        results = {launch.kind: launch.result() for launch in launches}
        (root / 'stops.json').write_text(json.dumps({   # the figures, for a report
            kind: {'exit_code': r['code'], 'bag_closed': r['closed'],
                   'trials_csv_rows': len(r['rows']), 'bag_trials': len(r['bag_trials']),
                   'stop': r['summary'].get('stop'), 'orphans': len(r['orphans'])}
            for kind, r in results.items()}, indent=1))
    finally:
        for launch in launches:
            if launch.proc.poll() is None:
                launch.proc.kill()
        if mounted:
            subprocess.run(['umount', '-l', str(disk)])
    return results


def check_kept(result, kind: str, code: int) -> None:
    """The exit code, no orphans, a closed bag, and the finished trials in trials.csv."""
    assert result['code'] == code, result['log'][-3000:]
    assert not result['orphans'], result['orphans']
    assert result['closed'] in (True, None), result['log'][-3000:]
    assert result['closed'] or not result['rows'], 'finished trials and no closed bag'
    assert result['summary']['stop']['kind'] == kind
    # trials.csv holds the trials the bag holds (the launcher may have seen one less; after
    # the recorder stopped on a full disk, it may have more)
    rows, in_bag = result['rows'], result['bag_trials']
    assert rows == list(range(len(rows)))
    assert rows[:len(in_bag)] == in_bag[:len(rows)]
    assert len(in_bag) - len(rows) <= 1


def test_sigterm_stops_every_node_and_keeps_the_finished_trials(stops):
    result = stops['sigterm']
    check_kept(result, 'SIGTERM', EXIT['SIGTERM'])
    assert len(result['rows']) >= 1, 'the signal came after a trial had finished'
    assert 'interrupted (SIGTERM received)' in result['log']


def test_sigint_in_the_start_up_stops_every_node(stops):
    result = stops['sigint']
    check_kept(result, 'SIGINT', EXIT['SIGINT'])
    assert 'interrupted (SIGINT received)' in result['log']


def test_sigint_before_the_first_trial_ends_is_a_clean_stop(stops):
    """A summary of no trial: each claim says it has too few trials, no traceback."""
    result = stops['sigint_in_trial']
    check_kept(result, 'SIGINT', EXIT['SIGINT'])
    assert 'interrupted (SIGINT received)' in result['log']
    assert 'Traceback' not in result['log'], result['log'][-3000:]
    assert result['rows'] == [] and result['summary']['conditions']['no_macros']['trials'] == 0
    claims = [c for c in result['summary']['claims'] if c['verdict'] != 'not run']
    assert {c['key'] for c in claims} == {'N1', 'N2', 'N3', 'N4', 'S1'}
    for claim in claims:
        assert claim['note'].startswith('too few trials: the test needs at least '), claim
        assert claim['note'].endswith('the run has 0') and claim['value'] is None, claim


def test_a_simulator_killed_outright_is_named_and_the_finished_trials_kept(stops):
    result = stops['killed']
    check_kept(result, 'node_failed', EXIT['node_failed'])
    assert result['rows']
    assert 'FAILED: simulator exited with code -9 (SIGKILL)' in result['log']
    assert 'the run completed' not in result['log']


def test_a_simulator_that_refuses_its_parameters_fails_the_run(stops):
    result = stops['refused']
    assert result['code'] == EXIT['node_failed'], result['log'][-3000:]
    assert not result['orphans']
    assert "FAILED: simulator exited with code 2: [FATAL] invalid parameter 'retransmit_after'" \
        in result['log']
    assert 'the run completed' not in result['log']
    assert result['rows'] == [] and result['summary']['stop']['kind'] == 'node_failed'


def test_the_timeout_stops_the_run_and_keeps_the_finished_trials(stops):
    result = stops['timeout']
    check_kept(result, 'timeout', EXIT['timeout'])
    assert 'FAILED: timed out after 15 s' in result['log']


def test_a_full_disk_is_named_and_the_finished_trials_kept(stops):
    if 'full_disk' not in stops:
        pytest.skip('cannot mount a tmpfs here (needs root)')
    result = stops['full_disk']
    check_kept(result, 'no_space', EXIT['no_space'])
    assert 'No space left on device' in result['summary']['stop']['cause']
    assert 'FAILED: ' in result['log'] and 'No space left on device' in result['log']
    assert result['rows'], 'the disk ran full after a trial had finished'


def test_processes_of_finds_the_processes_naming_a_run_but_its_launcher(tmp_path):
    run = tmp_path / 'run'
    argv = [sys.executable, '-c', 'import sys; sys.stdin.read()']
    procs = {kind: subprocess.Popen([*argv, *extra], stdin=subprocess.PIPE)
             for kind, extra in (('node', ['--params-file', str(run / 'params' / 'x.yaml')]),
                                 ('launcher', ['cr_bringup.experiment', '--out', str(run)]),
                                 ('other', [str(tmp_path / 'other')]))}
    try:
        found = processes_of(run)
        assert procs['node'].pid in found and str(run) in found[procs['node'].pid]
        assert procs['launcher'].pid not in found and procs['other'].pid not in found
    finally:
        for proc in procs.values():
            proc.stdin.close()
            proc.wait(30)
    assert not processes_of(run)
