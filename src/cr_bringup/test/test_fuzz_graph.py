"""Fuzz test of the whole node graph: generated messages of every subscribed type
(cr_bringup.fuzz, hypothesis) published into a running lockstep graph of real processes.

No single message may stall or poison the graph: after the injection the graph keeps
stepping (trials keep ending), no node has died and every node stops cleanly, the learners'
weights stay finite, and every message that a node must refuse is counted on /diagnostics.
The injected input may change the trials (lockstep determinism holds for the graph's own
input only), never stop them. The longer campaign is ``scripts/fuzz_graph.py``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from cr_bringup import fuzz
from cr_bringup.graph import ROBOTS, graph_nodes
from cr_bringup.graph_run import GraphRun
from cr_learner import checkpoint

pytestmark = [pytest.mark.ros, pytest.mark.slow]

#: Batches of generated messages (hypothesis examples), each published at once.
BATCHES = 40


def trials_ended(run: GraphRun) -> int:
    """Trials the simulator says it has ended (a forged END on /trial_event fools the
    observer's own count, not the simulator's)."""
    return int(run.counter('/simulator', 'trials'))


def test_generated_input_never_stalls_or_poisons_the_graph(tmp_path):
    run = GraphRun(graph_nodes(seed=2, trials=0, use_macros=True, run_dir=tmp_path,
                               observers=1), tmp_path)
    injector = fuzz.Injector(run.node)
    try:
        run.spin_until(lambda: trials_ended(run) >= 1, 600, 'the first trial')
        run.spin_until(injector.matched, 120, 'the subscribers of every input')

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
        assert sent >= BATCHES and all(injector.sent[t] > 0 for t in ('/cr1/vision/state',
                                                                      '/cr2/wheels/cmd'))
        # the graph keeps stepping: two more trials end, every node alive
        ended = trials_ended(run)
        run.spin_until(lambda: trials_ended(run) >= ended + 2, 600, 'two more trials')
        # every message a node must refuse is counted on /diagnostics
        required = injector.required()

        def counted():
            return all(fuzz.rejected_total(run.diagnostics.get(node, {})) >= n
                       for node, n in required.items())
        run.spin_until(counted, 120, f'the rejections {required} on /diagnostics')
    finally:
        codes = run.close(check=False)
    assert all(code == 0 for code in codes.values()), codes
    for ns, _, _ in ROBOTS:
        agent = checkpoint.load(tmp_path / f'{ns.strip("/")}_learner.npz')
        assert np.isfinite(agent.theta).all() and np.isfinite(agent.traces).all()
        assert all(math.isfinite(v) for v in agent.books().values() if isinstance(v, float))
