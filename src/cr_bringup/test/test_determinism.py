"""Determinism by construction of the lockstep graph: same seed, same trials -- run after run,
under CPU stress, and with message faults on every topic -- as the batch engine.

Short runs (a seed whose first trials are short); the full 10 + 5 consecutive runs and the
fault figures at 1 %, 5 % and 20 % drop are ``benchmarks/determinism.py`` and
``benchmarks/faults.py`` (results in benchmarks/results/).
"""
from __future__ import annotations

from pathlib import Path
import subprocess
import sys

from cr_bag.analysis import trial_records
from cr_bag.reader import open_bag
from cr_bringup import experiment
from cr_bringup.graph import faultable_topics, graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_common.faults import FaultSpec, FAULTY_SUFFIX, parse_faults
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials
import pytest

SEED = 28          # its first trials are short (the batch engine: 286 steps for 5)
TRIALS = 5
#: Busy processes beside the stressed run: one, beside the suite's other workers on a
#: 2-core machine (benchmarks/determinism.py keeps every core busy)
STRESS = 1
#: Faults on every topic a node reads: drops, duplicates, and jitter that reorders.
FAULTS = 'drop=0.05,duplicate=0.05,jitter=0.01'


@pytest.fixture(scope='module')
def expected():
    learners = tuple(LearnerConfig(role=r, use_macros=True) for r in ('sender', 'receiver'))
    return run_trials(load().task('rendered'), learners, SEED, [0], TRIALS)[0]


def recorded_run(run_dir: Path, trials: int = TRIALS, faults=None,
                 composed: bool = False) -> GraphRun:
    """A recorded lockstep run to its end; its records as followed and as in the bag.
    ``composed``: every node in one process (cr_bringup.container).
    """
    run = GraphRun(graph_nodes(seed=SEED, trials=trials, use_macros=True, run_dir=run_dir,
                               observers=1, record=True, faults=faults,
                               retransmit_after=0.1 if faults else None,
                               run_info={'seed': SEED, 'condition': 'macros'}), run_dir,
                   composed=composed)
    try:
        run.wait_finished(timeout=900)
    finally:
        run.codes = run.close(check=False)
    run.bag_records = trial_records(open_bag(run_dir / 'bag'))
    return run


# -- the graph description (no processes) ------------------------------------------------------
def test_faults_put_a_proxy_between_each_topic_and_its_readers():
    faults = parse_faults(['drop=0.05', '/cr1/cmd_vel:drop=0.2'], faultable_topics())
    specs = {s.name: s for s in graph_nodes(trials=3, faults=faults, fault_seed=4,
                                            retransmit_after=0.1)}
    proxy = specs['fault_proxy']
    assert sorted(proxy.params['topics']) == sorted(faultable_topics())
    assert proxy.params['seed'] == 4
    k = proxy.params['topics'].index('/cr1/cmd_vel')
    assert proxy.params['faults'][k] == 'drop=0.2'
    assert proxy.params['latched'] == ['/cr1/learner/trial', '/cr2/learner/trial']
    sim = specs['simulator']
    assert set(sim.params['faulty_topics']) == set(faultable_topics())
    assert sim.params['retransmit_after'] == 0.1
    assert sim.remaps['/cr1/cmd_vel'] == '/cr1/cmd_vel' + FAULTY_SUFFIX
    assert '/clock' not in sim.remaps             # the simulator publishes the clock
    assert specs['cr1/wheels'].remaps == {'/cr1/learner/decision': '/cr1/learner/decision'
                                          + FAULTY_SUFFIX, '/clock': '/clock' + FAULTY_SUFFIX}
    assert specs['cr2/learner'].remaps['/trial_event'] == '/trial_event' + FAULTY_SUFFIX
    assert specs['cr2/learner'].params['books_repeat'] == 0.1
    assert 'fault_proxy' not in {s.name for s in graph_nodes(trials=3)}
    with pytest.raises(ValueError, match='not faultable'):
        graph_nodes(trials=3, faults={'/cr1/pose': FaultSpec(drop=0.1)})


def test_the_launcher_refuses_bad_faults_before_anything_starts(capsys):
    assert experiment.main(['--fault', 'drop=1.5', '--no-record']) == 2
    assert experiment.main(['--fault', '/nowhere:drop=0.1', '--no-record']) == 2
    assert 'not a faultable topic' in capsys.readouterr().err


# -- real graphs -------------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.slow
def test_consecutive_recorded_runs_and_a_run_under_cpu_stress_equal_the_batch_engine(
        tmp_path, expected):
    """Runs in a row -- one composed (every node in one process), then one of separate
    processes beside a busy process (:data:`STRESS`) --: the same records as followed, as in
    each bag, and as the batch engine's. (The same seed's composed run with the Foxglove
    bridge is test_foxglove_bridge's; an unloaded run of separate processes equals the batch
    engine in test_supervision's.)
    """
    run = recorded_run(tmp_path / 'composed', composed=True)
    assert all(c == 0 for c in run.codes.values()), run.codes
    assert run.record_array()[0].tobytes() == expected.tobytes()
    assert run.bag_records.tobytes() == expected.tobytes()
    busy = [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(STRESS)]
    try:
        run = recorded_run(tmp_path / 'stressed')
    finally:
        for proc in busy:
            proc.kill()
            proc.wait()
    assert all(c == 0 for c in run.codes.values()), run.codes
    assert run.record_array()[0].tobytes() == expected.tobytes()
    assert run.bag_records.tobytes() == expected.tobytes()


@pytest.mark.ros
@pytest.mark.slow
def test_message_faults_on_every_topic_cost_time_not_trials(tmp_path, expected):
    """Drops, duplicates and reordering on every topic a node reads: the trials complete,
    steps are retransmitted, and the records are the batch engine's. Composed (the fault
    proxy too: one process); benchmarks/faults.py runs separate processes at 1, 5 and 20 %.
    """
    trials = 3
    run = recorded_run(tmp_path, trials, parse_faults([FAULTS], faultable_topics()),
                       composed=True)
    assert all(c == 0 for c in run.codes.values()), run.codes
    assert run.record_array()[0].tobytes() == expected[:trials].tobytes()
    assert run.bag_records.tobytes() == expected[:trials].tobytes()
    proxy = run.diagnostics['/fault_proxy']
    assert sum(int(v) for k, v in proxy.items() if k.endswith('_dropped')) > 0
    assert sum(int(v) for k, v in proxy.items() if k.endswith('_duplicated')) > 0
    assert run.counter('/simulator', 'steps_retransmitted') > 0
