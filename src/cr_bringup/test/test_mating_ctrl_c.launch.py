"""launch_testing: Ctrl-C in the terminal of ``ros2 launch cr_bringup mating.launch.py`` stops
every node with exit code 0 and no traceback, the recorder's bag closed.

    source install/setup.bash && source .ros2-tools/setup.bash     # the tools: .ci/run
    launch_test src/cr_bringup/test/test_mating_ctrl_c.launch.py

``ros2 launch`` runs as a user starts it, in a process group of its own (``setsid``), as a
terminal's foreground job. Once the first trial has ended, SIGINT goes to that whole process
group, as a terminal sends Ctrl-C: ros2 launch and every node get it, and launch then passes
its own SIGINT on to each node as well.
"""
import os
from pathlib import Path
import re
import signal
import tempfile
import time
import unittest

from cr_bringup.graph import graph_nodes
from cr_common.processes import claim_domain_id
from cr_interfaces.msg import TrialEvent
import launch
import launch_testing
import launch_testing.asserts
import launch_testing.markers
import rclpy

#: The launch's processes, as ros2 launch names them in its output (executable-N).
NODES = sorted(spec.executable for spec in graph_nodes(record=True, run_dir='.'))
#: Python's report, in launch's own (unprefixed) output, of a KeyboardInterrupt that arrived
#: while it ran a callback it cannot raise from (a weakref's): the SIGINT the test sent
IGNORED_INTERRUPT = re.compile(r'^Exception ignored in: .*?^KeyboardInterrupt:[^\n]*\n?',
                               re.MULTILINE | re.DOTALL)
RUN_DIR = Path(tempfile.mkdtemp(prefix='cr_launch_test_'))
_DOMAIN = claim_domain_id()        # an isolated domain for this test and the launch's nodes


@launch_testing.markers.keep_alive      # until the tests end, not when ros2 launch ends
def generate_test_description():
    mating = launch.actions.ExecuteProcess(
        cmd=['setsid', 'ros2', 'launch', 'cr_bringup', 'mating.launch.py', 'trials:=0',
             'seed:=2', 'record:=true', f'run_dir:={RUN_DIR}', 'observers:=1'],
        name='ros2_launch', output='screen', sigterm_timeout='60', sigkill_timeout='30')
    return launch.LaunchDescription([mating, launch_testing.actions.ReadyToTest()]), {
        'mating': mating}


class TestCtrlC(unittest.TestCase):

    def test_ctrl_c_after_the_first_trial(self, proc_info, mating):
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node('launch_test_observer', context=context)
        ends = []
        node.create_subscription(TrialEvent, '/trial_event', lambda m: ends.append(m.trial)
                                 if m.kind == TrialEvent.END else None, 1000)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 900
        try:
            while time.monotonic() < deadline and not ends:
                executor.spin_once(timeout_sec=0.1)
        finally:
            node.destroy_node()
            rclpy.shutdown(context=context)
        self.assertEqual(ends[:1], [0], 'the first trial never ended')
        group = mating.process_details['pid']        # setsid: the group's leader
        self.assertEqual(os.getpgid(group), group)
        os.killpg(group, signal.SIGINT)
        proc_info.assertWaitForShutdown(process=mating, timeout=300)


@launch_testing.post_shutdown_test()
class TestTheEnd(unittest.TestCase):

    def test_every_node_stopped_cleanly(self, proc_info, proc_output, mating):
        launch_testing.asserts.assertExitCodes(proc_info, process=mating)
        text = ''.join(io.text.decode(errors='replace') for io in proc_output[mating])
        # stopped by the SIGINT: launch says so, or -- its nodes got the same SIGINT, and the
        # simulator (no trial limit here: it ends only when stopped) may be gone before launch
        # handles its own -- launch shut down because the simulator it requires had ended
        self.assertTrue('user interrupted with ctrl-c (SIGINT)' in text
                        or 'process[simulator-1] was required: shutting down' in text, text)
        finished = sorted(re.findall(r'\[(\w+)-\d+\]: process has finished cleanly', text))
        self.assertEqual(finished, NODES, text[-5000:])
        # the nodes' own output, and launch's but for the one report Python may print of
        # the very SIGINT sent to it (it landed in a weakref callback: "Exception ignored
        # in ... KeyboardInterrupt", launch's interpreter, not a node)
        checked = IGNORED_INTERRUPT.sub('', text)
        for bad in ('process has died', 'Traceback', 'KeyboardInterrupt'):
            self.assertNotIn(bad, checked, text[-5000:])
        self.assertIn('[recorder]: closed ', text)        # the recorder's last word
