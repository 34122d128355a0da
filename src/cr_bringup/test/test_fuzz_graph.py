"""Fuzz test of the whole node graph: generated messages of every subscribed type
(graph_fuzz.py beside this file, hypothesis) published into a running lockstep graph
(composed: every node in one real process, cr_bringup.container, the same nodes as separate
processes; the injector is another).

No single message may stall or poison the graph: after the injection the graph keeps
stepping (trials keep ending), no node has died and every node stops cleanly, the learners'
weights stay finite, and every message that a node must refuse is counted on /diagnostics.
The injected input may change the trials (lockstep determinism holds for the graph's own
input only), never stop them. The longer campaign is ``scripts/fuzz_graph.py``.
"""
from __future__ import annotations

import math
import time

from builtin_interfaces.msg import Time
from cr_bringup.graph import graph_nodes, ROBOTS
from cr_bringup.graph_run import GraphRun, TimedOut
from cr_common.node import ns_stamp
from cr_interfaces.msg import Decision, VisualState
from cr_learner import checkpoint
from cr_learner.config import LearnerConfig
from cr_sim.config import load
from cr_sim.trial import run_trials
from geometry_msgs.msg import TwistStamped
import graph_fuzz as fuzz
from hypothesis import given, HealthCheck, Phase, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: Batches of generated messages (hypothesis examples), each published at once.
BATCHES = 40
#: forged /clock messages of an attempt between two of its states: a state poisons the
#: learner only if a forged /clock is the newest it has taken when the state comes, and the
#: composed graph's own /clock comes about once a millisecond
STATE_EVERY = 10
#: s for which an attempt of the forged-clock test sends its /clock again and again
FORGED_CLOCK_S = 0.4


def trials_ended(run: GraphRun) -> int:
    """Trials the simulator says it has ended (a forged END on /trial_event fools the
    observer's own count, not the simulator's).
    """
    return int(run.counter('/simulator', 'trials'))


def assert_clean_exits(run, codes) -> None:
    """Every process exited 0; else which did not, and the end of each one's log."""
    bad = {name: code for name, code in codes.items() if code != 0}
    assert not bad, (bad, {name: run.group.last_run_log(name)[-2000:] for name in bad})


def test_generated_input_never_stalls_or_poisons_the_graph(tmp_path):
    run = GraphRun(graph_nodes(seed=2, trials=0, use_macros=True, run_dir=tmp_path,
                               observers=1), tmp_path, composed=True)
    injector = fuzz.Injector(run.node)
    try:
        run.spin_until(lambda: trials_ended(run) >= 1, 600, 'the first trial')
        run.spin_until(injector.matched, 120, 'the subscribers of every input')
        injector.handshake(run)

        @settings(max_examples=BATCHES, deadline=None, database=None, derandomize=True,
                  phases=(Phase.explicit, Phase.generate),
                  suppress_health_check=list(HealthCheck))
        @given(st.lists(fuzz.message_specs(), min_size=1, max_size=8))
        def inject(batch):
            injector.trial = trials_ended(run)
            for topic, spec in batch:
                injector.publish(topic, spec)
            for _ in range(4):
                run.executor.spin_once(timeout_sec=0.01)
            assert not run.failed(), run.failed()

        inject()
        sent = sum(injector.sent.values())
        reached = sum(1 for n in injector.sent.values() if n)
        assert sent >= BATCHES and reached >= len(fuzz.TARGETS) // 2, injector.sent
        # the graph keeps stepping: two more trials end, every node alive
        ended = trials_ended(run)
        run.spin_until(lambda: trials_ended(run) >= ended + 2, 600, 'two more trials')
        # every message a node must refuse is counted on /diagnostics
        required = injector.required()
        try:
            run.spin_until(lambda: not injector.short(run), 120,
                           f'the rejections {required} on /diagnostics')
        except TimedOut:
            short = injector.short(run)
            pytest.fail(f'refusals undercounted since the handshake (counted, required): '
                        f'{short}; baseline {injector.baseline}; what was sent: '
                        f'{injector.expected}; diagnostics: '
                        f'{ {n: run.diagnostics.get(n) for n in short} }')
    finally:
        codes = run.close(check=False)
    assert_clean_exits(run, codes)
    for ns, _, _ in ROBOTS:
        agent = checkpoint.load(tmp_path / f'{ns.strip("/")}_learner.npz')
        assert np.isfinite(agent.theta).all() and np.isfinite(agent.traces).all()
        assert all(math.isfinite(v) for v in agent.books().values() if isinstance(v, float))


def test_the_messages_that_once_stopped_a_run_are_refused_and_change_nothing(tmp_path):
    """Issue 12's single messages, each once, in the middle of a lockstep run: a wheel command
    of 1e9 m/s (it hung the simulator), a state stamped 1e6 s ahead (it froze the learner), an
    attempt with NaN and 1e308 in its fields (accepted, uncounted), a /clock of -1 s (it ended
    every node on sim time). Each is counted where it arrives, the run goes on to end two more
    trials, and its trials are the batch engine's: nothing of them was used. Unlimited trials:
    a run of a few trials ended before the messages came once (CI), and a simulator that has
    ended counts nothing.
    """
    seed = 3
    run = GraphRun(graph_nodes(seed=seed, trials=0, use_macros=True, run_dir=tmp_path,
                               observers=1), tmp_path, composed=True)
    injector = fuzz.Injector(run.node)
    pub = injector.publishers
    try:
        run.spin_until(lambda: len(run.ends) >= 1 and injector.now_ns > 0, 600,
                       'the first trial')
        run.spin_until(injector.matched, 120, 'the subscribers of every input')
        # each single message below reaches its node only once that node has matched the
        # injector's publisher from its side: the handshake makes sure (graph_fuzz doc)
        injector.handshake(run, ['/cr1/cmd_vel', '/cr1/vision/state', '/cr1/learner/decision'])
        now = injector.now_ns
        frame = 'cr1/camera'
        absurd = TwistStamped(header=Header(stamp=ns_stamp(now), frame_id='cr1/base_link'))
        absurd.twist.linear.x = 1e9
        pub['/cr1/cmd_vel'].publish(absurd)
        pub['/cr1/vision/state'].publish(VisualState(
            header=Header(stamp=ns_stamp(now + 10**6 * fuzz.SEC), frame_id=frame),
            feature=VisualState.FACE, angle=0.5, size=0.5, bearing=0.0, area=100.0))
        pub['/cr1/learner/decision'].publish(Decision(
            header=Header(stamp=ns_stamp(now), frame_id=frame), action=0,
            option=Decision.NO_OPTION, attempt=True, learning=True, beta=math.nan,
            q_values=[1e308] * 12, td_error=math.nan, reward=1e308))
        expected = {('/simulator', 'rejected_command'), ('/cr1/learner', 'rejected_future'),
                    ('/cr1/wheels', 'rejected_decision'), ('/cr1/ir_link', 'rejected_decision')}
        robot_nodes = [f'{ns}/{n}' for ns, _, _ in ROBOTS for n in fuzz.ROBOT_NODES]

        def clock_refused():        # /clock is best effort: sent until every node has one
            pub['/clock'].publish(Clock(clock=Time(sec=-1, nanosec=0)))
            return all(run.counter(n, 'rejected_clock') >= 1 for n in robot_nodes)
        run.spin_until(clock_refused, 120, 'a /clock of -1 s refused by every robot node')

        def missing():
            return [(n, k) for n, k in sorted(expected) if run.counter(n, k) < 1]
        try:
            run.spin_until(lambda: not missing(), 120, f'the refusals {sorted(expected)}')
        except TimedOut:
            pytest.fail(f'never counted: {missing()}; diagnostics: '
                        f'{ {n: run.diagnostics.get(n) for n, _ in missing()} }')
        assert not run.failed(), run.failed()
        ended = len(run.ends)
        run.spin_until(lambda: len(run.records) >= ended + 2, 600, 'two more trials')
        assert sorted(run.ends) == list(range(len(run.ends)))
        trials = len(run.records)
        learners = tuple(LearnerConfig(role=role, use_macros=True)
                         for role in ('sender', 'receiver'))
        batch = run_trials(load().task('rendered'), learners, seed, [0], trials)[0]
        assert run.record_array()[0].tobytes() == batch.tobytes()
    finally:
        codes = run.close(check=False)
    assert_clean_exits(run, codes)
    for ns, _, _ in ROBOTS:
        agent = checkpoint.load(tmp_path / f'{ns.strip("/")}_learner.npz')
        assert np.isfinite(agent.theta).all()


def test_a_forged_clock_and_a_state_of_its_time_do_not_freeze_the_learner(tmp_path):
    """Found by the fuzz campaign: a /clock 10 s ahead, then a state stamped with it, made the
    learner take that state as its newest, so every real state was stale and the lockstep
    graph stalled for good. Sent until it happens, one attempt every 3 s: the learner drops
    the reference after a few stale states (references_dropped) -- about 1.5 s with steps
    repeated after 0.1 s --, the IR link the decision it made of it (the same rule), and the
    run goes on to end trials again; an attempt sent before the drop was seen may poison it
    once more, which costs time only. (Its count of stale states tells nothing: a repeated
    step is stale too.) An attempt is the forged /clock again every millisecond for
    :data:`FORGED_CLOCK_S` with the state among them every :data:`STATE_EVERY`: the
    learner's clock is the newest /clock it has taken (best effort, a queue of one), and a
    lagging executor takes it late; one forged /clock alone was nearly always replaced by the
    simulator's next one before it was taken (the state then refused as from the future), so
    that on a loaded machine the pair was sent a hundred times before one poisoned the
    learner. With the state sent once an attempt, the faster composed graph (its own /clock
    about once a millisecond) took 2-10 attempts, 17-48 under load and once more than 200;
    a state that comes after the poisoning repeats its decision, one refused as from the
    future changes nothing.
    Unlimited trials: a short run could end before a pair poisons it. Steps repeated after
    0.1 s: each repeat is one more stale state, whatever the period (0.5 s by default).
    """
    run = GraphRun(graph_nodes(seed=4, trials=0, use_macros=True, run_dir=tmp_path,
                               observers=1, retransmit_after=0.1), tmp_path, composed=True)
    injector = fuzz.Injector(run.node)
    pub = injector.publishers
    try:
        run.spin_until(lambda: run.counter('/cr1/learner', 'steps') > 0
                       and injector.now_ns > 0, 600, 'the first steps')
        run.spin_until(injector.matched, 120, 'the subscribers of every input')
        next_send = [0.0]

        def forge(ahead) -> None:
            """The forged /clock every millisecond for FORGED_CLOCK_S, the state among them
            every STATE_EVERY of them after the first quarter.
            """
            state = VisualState(header=Header(stamp=ahead, frame_id='cr1/camera'),
                                feature=VisualState.NONE, angle=math.nan, size=math.nan,
                                bearing=math.nan, area=math.nan)
            begun = time.monotonic()
            sent = 0
            while time.monotonic() - begun < FORGED_CLOCK_S:
                pub['/clock'].publish(Clock(clock=ahead))
                sent += 1
                if time.monotonic() - begun >= FORGED_CLOCK_S / 4 and sent % STATE_EVERY == 0:
                    pub['/cr1/vision/state'].publish(state)
                time.sleep(0.001)

        def poisoned_and_healed():
            if run.counter('/cr1/learner', 'references_dropped') >= 1:
                return True
            if time.monotonic() >= next_send[0]:   # one attempt at a time
                forge(ns_stamp(injector.now_ns + 10 * fuzz.SEC))
                next_send[0] = time.monotonic() + 3.0
            return False
        run.spin_until(poisoned_and_healed, 600, 'a forged reference dropped')
        healed_at = trials_ended(run)
        run.spin_until(lambda: trials_ended(run) >= healed_at + 2, 600,
                       'two more trials after the reference was dropped')
        assert not run.failed(), run.failed()
        assert sorted(run.ends) == list(range(len(run.ends)))
    finally:
        codes = run.close(check=False)
    assert_clean_exits(run, codes)
