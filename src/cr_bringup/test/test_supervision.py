"""Supervision (cr_bringup.graph_run): a node that dies is started again and the run goes on.

One recorded lockstep run; in six of its trials one node is killed outright (SIGKILL): a
learner, the recorder, the simulator, an IR link, a vision node, a wheels node -- one of each
type. Each comes back (the learner from the checkpoint its log names, the recorder in the
next file of the bag, the simulator from its state file, the IR link in a new session its
partner accepts), the trial it broke is placed again, and the run ends with all its trials,
every node stopping cleanly and a closed bag holding them all. In a seventh, a vision node is
frozen (SIGSTOP): it hears none of the repeats of the step that the other robot's vision
hears, as a node deaf to a restarted simulator does (cr_bringup.deafness), and the supervisor
kills it and starts it again. Every trial is the batch
engine's, bit for bit: a trial placed again runs as it would have. The campaign -- every node
type killed three times at random moments, through the launcher -- is
``benchmarks/bench_supervision.py``.

A recorder restarted records nothing twice: the latched topics' history (the learners' books,
``/rosout``) that DDS hands the new recorder holds what its predecessor already wrote. Its new
process is frozen at once (SIGSTOP), so that it hears no node: the supervisor starts it once
more, as it would one that a DDS fault kept from hearing them.
"""
from __future__ import annotations

from collections import Counter
import re
import signal
import time

from cr_bag.analysis import trial_records
from cr_bag.info import mcap_files
from cr_bag.reader import BagScan, open_bag
from cr_bringup.graph import graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_interfaces.msg import TrialBooks, TrialEvent
from cr_learner import checkpoint
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials
import numpy as np
import pytest
from rclpy.serialization import deserialize_message

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SEED = 9
TRIALS = 13
#: The books of each learner (latched, with history) and the trial events.
BOOKS = ('/cr1/learner/trial', '/cr2/learner/trial')
EVENTS = '/trial_event'
#: (trial, node): the node killed shortly after that trial began
KILLS = ((1, 'cr1/learner'), (3, 'recorder'), (5, 'simulator'), (7, 'cr2/ir_link'),
         (9, 'cr1/vision'), (11, 'cr2/wheels'))
#: s after which the simulator repeats a step that is not answered (the default is 0.5)
RETRANSMIT_AFTER = 0.2
#: s after which a restarted node not up yet is started once more (GraphRun)
START_AGAIN_AFTER = 3.0
#: (trial, node): the node frozen (SIGSTOP) shortly after that trial began: deaf
FROZEN = (10, 'cr2/vision')


@pytest.fixture(scope='module')
def supervised(tmp_path_factory):
    out = tmp_path_factory.mktemp('supervised')
    # steps repeated after 0.2 s (not 0.5): the frozen vision is found deaf in 2 s, not 7
    run = GraphRun(graph_nodes(seed=SEED, trials=TRIALS, run_dir=out, record=True,
                               observers=1, retransmit_after=RETRANSMIT_AFTER), out,
                   max_restarts=2)
    killed = []
    try:
        for trial, name in sorted((*KILLS, FROZEN)):
            run.spin_until(lambda: trial in run.starts, 600, f'trial {trial}')
            moment = time.monotonic() + 0.3
            run.spin_until(lambda: time.monotonic() > moment, 0, 'the moment')
            if (trial, name) == FROZEN:
                run.group.processes[name].send_signal(signal.SIGSTOP)
            elif run.group.processes[name].poll() is None:
                run.group.kill(name, signal.SIGKILL)
                killed.append((max(run.starts), name))
        run.wait_finished(timeout=900)
    finally:
        codes = run.close(check=False)
    return {'run': run, 'codes': codes, 'killed': killed, 'bag': out / 'bag', 'out': out}


def test_every_killed_node_is_restarted_and_the_run_completes(supervised):
    run = supervised['run']
    assert [k for _, k in supervised['killed']] == [name for _, name in KILLS]
    assert [r['node'] for r in run.restarts if not r['deaf']] == [name for _, name in KILLS]
    deaf = [r for r in run.restarts if r['deaf']]
    assert FROZEN[1] in [r['node'] for r in deaf], run.restarts
    assert all('deaf to the simulator' in r['cause'] for r in deaf)
    assert all(r['code'] == -signal.SIGKILL for r in run.restarts)
    assert sorted(run.ends) == list(range(TRIALS))
    assert sorted(run.records) == list(range(TRIALS))
    assert run.replaced <= len(run.restarts)     # at most one trial placed again per restart
    assert all(code == 0 for code in supervised['codes'].values()), supervised['codes']


def test_the_killed_learner_resumed_from_its_checkpoint(supervised):
    """Its new process took the checkpoint its predecessor wrote as the trial began, and
    learned on from there: more steps in the end, finite weights.
    """
    log = supervised['run'].group.last_run_log('cr1/learner')
    resumed = re.search(r'resumed from (\S+) at step (\d+)', log)
    path = supervised['out'] / 'cr1_learner.npz'
    assert resumed and resumed[1] == str(path), log[-2000:]
    final = checkpoint.load(path)
    assert final.n_steps > int(resumed[2])
    assert np.isfinite(final.theta).all() and np.isfinite(final.traces).all()


def test_every_trial_is_the_batch_engines(supervised):
    learners = tuple(LearnerConfig(role=role, use_macros=True) for role in ('sender', 'receiver'))
    batch = run_trials(load().task('rendered'), learners, SEED, [0], TRIALS)[0]
    graph = supervised['run'].record_array()[0]
    assert [t for t in range(TRIALS) if graph[t].tobytes() != batch[t].tobytes()] == []


def test_the_bag_is_continued_in_a_second_file_and_holds_every_trial(supervised):
    reader = open_bag(supervised['bag'])
    assert reader.closed
    again = sum(r['node'] == 'recorder' for r in supervised['run'].started_again)
    files = reader.get_metadata().relative_file_paths
    assert 2 <= len(files) <= 2 + again and files == bag_files(len(files)), files
    records = trial_records(reader)
    assert records.tobytes() == supervised['run'].record_array()[0].tobytes(), \
        trials_in_files(supervised['bag'])


def bag_files(n: int) -> list:
    """The names of a bag's first ``n`` files, in order."""
    return [f'bag_{i}.mcap' for i in range(n)]


def trials_in_files(bag) -> str:
    """For a failure's message: the trials of the ENDs and of each learner's books in each
    file of the bag.
    """
    lines = []
    for path in mcap_files(bag):
        found: dict = {}
        for record, channel, _ in BagScan(bag, [path], strict=False):
            if channel is not None and channel.topic in (*BOOKS, EVENTS):
                cls = TrialEvent if channel.topic == EVENTS else TrialBooks
                msg = deserialize_message(bytes(record.data), cls)
                if cls is TrialBooks or msg.kind == TrialEvent.END:
                    found.setdefault(channel.topic, []).append(msg.trial)
        lines.append(f'{path.name}: {found}')
    return '\n'.join(lines)


def recorded(bag) -> Counter:
    """How often each message of a latched topic or /trial_event is in the bag's files: by
    (topic, publish time, CDR bytes) -- a message published again (a learner repeating its
    books while it waits, an END sent again) has a publish time of its own.
    """
    scan = BagScan(bag, mcap_files(bag), strict=False)
    return Counter((channel.topic, record.publish_time, bytes(record.data))
                   for record, channel, _ in scan
                   if channel is not None and (channel.topic in (*BOOKS, EVENTS)
                                               or 'transient_local' in channel.metadata.get(
                                                   'offered_qos_profiles', '')))


def books_in(bag) -> set:
    """(topic, trial) of the books of ended trials the bag's files hold so far."""
    return {(topic, deserialize_message(data, TrialBooks).trial)
            for topic, _, data in recorded(bag) if topic in BOOKS}


def test_the_bag_holds_each_message_once(supervised):
    twice = {k[:2]: n for k, n in recorded(supervised['bag']).items() if n > 1}
    assert not twice, twice


@pytest.fixture(scope='module')
def recorder_restarted(tmp_path_factory):
    """A recorded run whose recorder is killed in trial 1, once the bag holds the books of
    trial 0, and started again only after trial 1 has ended: its END and books were sent
    while no recorder was there. The run has no trial limit (it could otherwise end before
    the recorder is back, and a recorder started after the simulator has nothing to get its
    history from); it is stopped once trial 3 is complete.
    """
    out = tmp_path_factory.mktemp('recorder_restarted')
    frozen = []

    def freeze_the_restarted_recorder():
        proc = run.group.processes['recorder']
        if run.restarts and not frozen:
            proc.send_signal(signal.SIGSTOP)
            frozen.append(proc.pid)

    run = GraphRun(graph_nodes(seed=SEED, trials=0, run_dir=out, record=True, observers=1),
                   out, max_restarts=1, interrupt=freeze_the_restarted_recorder,
                   start_again_after=START_AGAIN_AFTER)
    bag = out / 'bag'
    try:
        run.spin_until(lambda: 1 in run.starts, 600, 'trial 1')
        run.spin_until(lambda: {(t, 0) for t in BOOKS} <= books_in(bag), 60,
                       'the books of trial 0 in the bag')
        run.group.kill('recorder', signal.SIGKILL)
        deadline = time.monotonic() + 120     # the observer alone: no supervision yet
        while 1 not in run.ends or not all(1 in b for b in run.books):
            assert time.monotonic() < deadline, 'trial 1 did not end'
            run.executor.spin_once(timeout_sec=0.05)
        run.spin_until(lambda: run.restarts and len(run.records) > 3, 600,
                       'trial 3, the recorder started again')
    finally:
        codes = run.close(check=False)
    return {'run': run, 'codes': codes, 'bag': bag}


def test_a_restarted_recorder_records_no_book_and_no_event_twice(recorder_restarted):
    run, bag = recorder_restarted['run'], recorder_restarted['bag']
    assert [r['node'] for r in run.restarts] == ['recorder']
    # its new process, frozen at once, never heard the graph: it was started once more
    # (once more if the next new one too was slow to hear them all on a loaded machine)
    again = [r['node'] for r in run.started_again]
    assert again and set(again) == {'recorder'}, run.started_again
    assert 'has heard only' in run.started_again[0]['why']
    assert all(code == 0 for code in recorder_restarted['codes'].values())
    reader = open_bag(bag)
    assert reader.closed
    files = reader.get_metadata().relative_file_paths
    assert 2 <= len(files) <= 2 + len(again) and files == bag_files(len(files)), files
    counts = recorded(bag)
    twice = {k[:2]: n for k, n in counts.items() if n > 1}
    assert not twice, twice
    assert {(t, n) for t in BOOKS for n in range(3)} <= books_in(bag)
    ends = {deserialize_message(data, TrialEvent).trial for topic, _, data in counts
            if topic == EVENTS and deserialize_message(data, TrialEvent).kind == TrialEvent.END}
    assert {0, 1, 2} <= ends                # also the END sent while the recorder was down
    # the trials complete in both when the run was stopped: the bag's are the run's
    records, graph = trial_records(reader), run.record_array()[0]
    n = min(len(records), len(graph))
    assert n > 3 and records[:n].tobytes() == graph[:n].tobytes()
