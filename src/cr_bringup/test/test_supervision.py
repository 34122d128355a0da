"""Supervision (cr_bringup.graph_run): a node that dies is started again and the run goes on.

One recorded lockstep run; in six of its trials one node is killed outright (SIGKILL): a
learner, the recorder, the simulator, an IR link, a vision node, a wheels node -- one of each
type. Each comes back (the learner from its checkpoint, the recorder in the next file of the
bag, the simulator from its state file, the IR link in a new session its partner accepts),
the trial it broke is placed again, and the run ends with all its trials, every node stopping
cleanly and a closed bag holding them all. Every trial is the batch engine's, bit for bit: a
trial placed again runs as it would have. The campaign -- every node type killed three times
at random moments, through the launcher -- is ``benchmarks/bench_supervision.py``.
"""
from __future__ import annotations

import signal
import time

import pytest

from cr_bag.analysis import trial_records
from cr_bag.reader import open_bag
from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEED = 9
TRIALS = 13
#: (trial, node): the node killed shortly after that trial began
KILLS = ((1, 'cr1/learner'), (3, 'recorder'), (5, 'simulator'), (7, 'cr2/ir_link'),
         (9, 'cr1/vision'), (11, 'cr2/wheels'))


@pytest.fixture(scope='module')
def supervised(tmp_path_factory):
    out = tmp_path_factory.mktemp('supervised')
    run = GraphRun(graph_nodes(seed=SEED, trials=TRIALS, run_dir=out, record=True,
                               observers=1), out, max_restarts=2)
    killed = []
    try:
        for trial, name in KILLS:
            run.spin_until(lambda: trial in run.starts, 600, f'trial {trial}')
            moment = time.monotonic() + 0.3
            run.spin_until(lambda: time.monotonic() > moment, 0, 'the moment')
            if run.group.processes[name].poll() is None:
                run.group.kill(name, signal.SIGKILL)
                killed.append((max(run.starts), name))
        run.wait_finished(timeout=900)
    finally:
        codes = run.close(check=False)
    return {'run': run, 'codes': codes, 'killed': killed, 'bag': out / 'bag'}


def test_every_killed_node_is_restarted_and_the_run_completes(supervised):
    run = supervised['run']
    assert [k for _, k in supervised['killed']] == [name for _, name in KILLS]
    assert [r['node'] for r in run.restarts] == [name for _, name in KILLS]
    assert all(r['code'] == -signal.SIGKILL for r in run.restarts)
    assert sorted(run.ends) == list(range(TRIALS))
    assert sorted(run.records) == list(range(TRIALS))
    assert run.replaced <= len(KILLS)            # at most one trial placed again per kill
    assert all(code == 0 for code in supervised['codes'].values()), supervised['codes']


def test_every_trial_is_the_batch_engines(supervised):
    learners = tuple(LearnerConfig(role=role, use_macros=True) for role in ('sender', 'receiver'))
    batch = run_trials(load().task('rendered'), learners, SEED, [0], TRIALS)[0]
    graph = supervised['run'].record_array()[0]
    assert [t for t in range(TRIALS) if graph[t].tobytes() != batch[t].tobytes()] == []


def test_the_bag_is_continued_in_a_second_file_and_holds_every_trial(supervised):
    reader = open_bag(supervised['bag'])
    assert reader.closed
    assert reader.get_metadata().relative_file_paths == ['bag_0.mcap', 'bag_1.mcap']
    records = trial_records(reader)
    assert records.tobytes() == supervised['run'].record_array()[0].tobytes()
