"""launch_testing: ``ros2 launch cr_bringup mating.launch.py trials:=3 record:=true`` runs the
graph in both namespaces, publishes every trial's START and END, and ends by itself when the
simulator has run its trials, every node exiting with code 0 and the bag closed.

    source install/setup.bash && source .ros2-tools/setup.bash     # the tools: .ci/run
    launch_test src/cr_bringup/test/test_mating_trials.launch.py

The launch under test is the real ``ros2 launch`` as a user starts it (a process of this
launch), so that its own end -- the simulator's exit shutting it down -- is what is tested.
"""
from pathlib import Path
import re
import tempfile
import time
import unittest

from cr_bag.reader import open_bag
from cr_bag.schema import StorageFilter
from cr_bringup.graph import graph_nodes
from cr_common.node import EVENT_HISTORY
from cr_common.processes import claim_domain_id
from cr_interfaces.msg import TrialEvent
import launch
import launch_testing
import launch_testing.asserts
import launch_testing.markers
import rclpy

TRIALS = 3
#: The launch's processes, as ros2 launch names them in its output (executable-N).
NODES = sorted(spec.executable for spec in graph_nodes(record=True, run_dir='.'))
RUN_DIR = Path(tempfile.mkdtemp(prefix='cr_launch_test_'))
_DOMAIN = claim_domain_id()        # an isolated domain for this test and the launch's nodes


@launch_testing.markers.keep_alive      # until the tests end, not when ros2 launch ends
def generate_test_description():
    mating = launch.actions.ExecuteProcess(
        cmd=['ros2', 'launch', 'cr_bringup', 'mating.launch.py', f'trials:={TRIALS}',
             'seed:=1', 'record:=true', f'run_dir:={RUN_DIR}', 'observers:=1'],
        name='ros2_launch', output='screen', sigterm_timeout='60', sigkill_timeout='30')
    return launch.LaunchDescription([mating, launch_testing.actions.ReadyToTest()]), {
        'mating': mating}


class TestTheRun(unittest.TestCase):

    def test_every_trial_starts_and_ends_then_the_launch_ends(self, proc_info, mating):
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node('launch_test_observer', context=context)
        events = []
        # as a late joiner: the events sent before this reader matched the simulator's writer
        # come from its history (a volatile reader could miss trial 0's START)
        node.create_subscription(TrialEvent, '/trial_event', events.append, EVENT_HISTORY)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 900
        try:
            while time.monotonic() < deadline and \
                    sum(e.kind == TrialEvent.END for e in events) < TRIALS:
                executor.spin_once(timeout_sec=0.1)
        finally:
            node.destroy_node()
            rclpy.shutdown(context=context)
        # an event sent again (a START or END the simulator repeats while it waits) counts once
        kinds = list(dict.fromkeys((e.trial, e.kind) for e in events))
        self.assertEqual(kinds, [(t, k) for t in range(TRIALS)
                                 for k in (TrialEvent.START, TrialEvent.END)])
        self.assertTrue(all(e.steps > 0 for e in events if e.kind == TrialEvent.END))
        proc_info.assertWaitForShutdown(process=mating, timeout=300)   # by itself


@launch_testing.post_shutdown_test()
class TestTheEnd(unittest.TestCase):

    def test_the_launch_and_every_node_exit_with_code_0(self, proc_info, proc_output, mating):
        launch_testing.asserts.assertExitCodes(proc_info, process=mating)
        text = ''.join(io.text.decode(errors='replace') for io in proc_output[mating])
        finished = sorted(re.findall(r'\[(\w+)-\d+\]: process has finished cleanly', text))
        self.assertEqual(finished, NODES, text[-5000:])
        self.assertNotIn('process has died', text)
        self.assertNotIn('Traceback', text)
        self.assertIn(f'[simulator]: {TRIALS} trials done', text)
        for namespace in ('cr1', 'cr2'):        # both robots' nodes ran
            self.assertIn(f'[{namespace}.ir_link]', text)

    def test_the_bag_is_closed_with_every_trial(self):
        reader = open_bag(RUN_DIR / 'bag')
        self.assertTrue(reader.closed)
        reader.set_filter(StorageFilter(topics=['/trial_event']))
        kinds = []
        while reader.has_next():
            topic, data, _ = reader.read_next()
            event = reader.decode(topic, data)
            kinds.append((event.trial, event.kind))
        self.assertEqual(sorted(set(kinds)), [(t, k) for t in range(TRIALS)
                                              for k in (TrialEvent.START, TrialEvent.END)])
