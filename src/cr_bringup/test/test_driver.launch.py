"""launch_testing: ``ros2 launch cr_bringup mating.launch.py sim:=false`` and a stand-in driver
for the sender's base, written against docs/hardware.md alone: the graph without its simulator
drives a robot that speaks only standard messages through a mating attempt.

The driver publishes ``/cr1/camera/image_raw`` (sensor_msgs/Image) with
``/cr1/camera/camera_info`` (sensor_msgs/CameraInfo), ``/cr1/odom`` (nav_msgs/Odometry),
``/tf`` and ``/tf_static`` (tf2_msgs/TFMessage) at 10 Hz of the wall clock, and takes
``/cr1/cmd_vel`` (geometry_msgs/TwistStamped), which it integrates into its odometry: no
message of the project. Its camera sees the partner's face straight ahead, 0.5 m away (the
image is rendered once by the project's camera model). The test passes when the sender's
nodes have answered the driver's images with velocity commands in ``cr1/base_link`` and its
IR link has sent a REQUEST (the test, not the driver, watches ``/cr1/ir/tx``).

    source install/setup.bash && source .ros2-tools/setup.bash     # the tools: .ci/run
    launch_test src/cr_bringup/test/test_driver.launch.py
"""
import math
import os
import re
import signal
import time
import unittest

from cr_common.diff_drive import arc, Pose2D, yaw_quaternion
from cr_common.processes import claim_domain_id
from cr_interfaces.msg import IrFrame
from cr_sim.camera import DEFAULT_CAMERA, render
from geometry_msgs.msg import TransformStamped, TwistStamped
import launch
import launch_testing
import launch_testing.asserts
import launch_testing.markers
from nav_msgs.msg import Odometry
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

#: s of wall time the graph has to attempt a mating (each image gives the sender one step).
TIMEOUT = 300.0
PERIOD = 0.1
_DOMAIN = claim_domain_id()        # an isolated domain for this test and the launch's nodes


@launch_testing.markers.keep_alive
def generate_test_description():
    # setsid: the test stops the graph as Ctrl-C in a terminal does (SIGINT to the group), and
    # the launch has time to stop its nodes (launch_testing's own stop gives it 5 s, and a
    # ros2 launch killed then leaves its nodes running in the domain)
    graph = launch.actions.ExecuteProcess(
        cmd=['setsid', 'ros2', 'launch', 'cr_bringup', 'mating.launch.py', 'sim:=false',
             'seed:=1'],
        name='ros2_launch', output='screen', sigterm_timeout='60', sigkill_timeout='30')
    return launch.LaunchDescription([graph, launch_testing.actions.ReadyToTest()]), {
        'graph': graph}


class StandInDriver:
    """The sender's base and camera as docs/hardware.md asks, standard messages only."""

    def __init__(self, node):
        self.node = node
        names = ('odom', 'base_link', 'camera_link', 'camera', 'ir_port')
        self.frame = {k: f'cr1/{k}' for k in names}
        # the partner 0.5 m ahead, facing the sender: its face in the middle of the image
        image = render([(1.0, 1.25, 0.0), (1.5, 1.25, math.pi)], 0, DEFAULT_CAMERA)
        h, w = image.shape[:2]
        self.image = Image(header=Header(frame_id=self.frame['camera']), height=h, width=w,
                           encoding='rgb8', step=3 * w, data=image.tobytes())
        ku, kv, cu, cv = DEFAULT_CAMERA.intrinsics()
        self.info = CameraInfo(header=Header(frame_id=self.frame['camera']), width=w,
                               height=h, distortion_model='equirectangular',
                               k=[ku, 0.0, cu, 0.0, kv, cv, 0.0, 0.0, 1.0])
        self.pose, self.twist, self.last = Pose2D(0.0, 0.0, 0.0), (0.0, 0.0), None
        self.commands = []
        self.image_pub = node.create_publisher(Image, '/cr1/camera/image_raw', 10)
        self.info_pub = node.create_publisher(CameraInfo, '/cr1/camera/camera_info', 10)
        self.odom_pub = node.create_publisher(Odometry, '/cr1/odom', 10)
        self.tf_pub = node.create_publisher(TFMessage, '/tf', 100)
        static = node.create_publisher(TFMessage, '/tf_static', QoSProfile(
            depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        now = node.get_clock().now().to_msg()
        static.publish(TFMessage(transforms=[
            self.transform('base_link', 'camera_link', now, z=0.12),
            self.transform('camera_link', 'camera', now, rotation=(-0.5, 0.5, -0.5, 0.5)),
            self.transform('base_link', 'ir_port', now, x=0.10, y=-0.025)]))
        node.create_subscription(TwistStamped, '/cr1/cmd_vel', self.on_cmd_vel, 10)
        node.create_timer(PERIOD, self.tick)

    def transform(self, parent, child, stamp, x=0.0, y=0.0, z=0.0,
                  rotation=(0.0, 0.0, 0.0, 1.0)) -> TransformStamped:
        t = TransformStamped(header=Header(stamp=stamp, frame_id=self.frame[parent]),
                             child_frame_id=self.frame[child])
        t.transform.translation.x, t.transform.translation.y = x, y
        t.transform.translation.z = z
        r = t.transform.rotation
        r.x, r.y, r.z, r.w = rotation
        return t

    def on_cmd_vel(self, msg: TwistStamped) -> None:
        self.commands.append(msg)
        self.twist = (msg.twist.linear.x, msg.twist.angular.z)

    def tick(self) -> None:
        now = self.node.get_clock().now()
        if self.last is not None:            # the base drives with the latest command
            self.pose = arc(self.pose, *self.twist, (now - self.last).nanoseconds / 1e9)
        self.last = now
        stamp = now.to_msg()
        self.image.header.stamp = self.info.header.stamp = stamp
        self.image_pub.publish(self.image)
        self.info_pub.publish(self.info)
        odom = Odometry(header=Header(stamp=stamp, frame_id=self.frame['odom']),
                        child_frame_id=self.frame['base_link'])
        odom.pose.pose.position.x, odom.pose.pose.position.y = self.pose.x, self.pose.y
        q = odom.pose.pose.orientation
        q.x, q.y, q.z, q.w = yaw_quaternion(self.pose.yaw)
        odom.twist.twist.linear.x, odom.twist.twist.angular.z = self.twist
        self.odom_pub.publish(odom)
        base = self.transform('odom', 'base_link', stamp, self.pose.x, self.pose.y,
                              rotation=yaw_quaternion(self.pose.yaw))
        self.tf_pub.publish(TFMessage(transforms=[base]))


class TestTheDriver(unittest.TestCase):

    def test_the_graph_drives_the_robot_through_a_mating_attempt(self, proc_info, graph):
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node('stand_in_driver', context=context)
        driver = StandInDriver(node)
        requests = []
        node.create_subscription(IrFrame, '/cr1/ir/tx', lambda m: requests.append(m)
                                 if m.kind == IrFrame.REQUEST else None, 100)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + TIMEOUT
        # every node of the launch, the partner's too: a node still importing when the test
        # stops the launch would end with a KeyboardInterrupt traceback
        nodes = {(f'/{ns}', name) for ns in ('cr1', 'cr2')
                 for name in ('vision', 'learner', 'wheels', 'ir_link')}

        def all_up():
            return nodes <= {(ns, n) for n, ns in node.get_node_names_and_namespaces()}
        try:
            while time.monotonic() < deadline and not (
                    requests and len(driver.commands) >= 5 and all_up()):
                executor.spin_once(timeout_sec=0.05)
            up = all_up()
        finally:
            node.destroy_node()
            rclpy.shutdown(context=context)
        decided = [c for c in driver.commands if c.header.stamp.sec or c.header.stamp.nanosec]
        self.assertGreaterEqual(len(decided), 5, 'no velocity commands came back')
        self.assertEqual({c.header.frame_id for c in decided}, {'cr1/base_link'})
        for c in decided:
            self.assertTrue(math.isfinite(c.twist.linear.x) and math.isfinite(c.twist.angular.z))
            self.assertEqual((c.twist.linear.y, c.twist.angular.x), (0.0, 0.0))
        self.assertTrue(requests, 'the sender never attempted a mating')
        self.assertEqual(requests[0].from_id, 1)
        self.assertTrue(up, 'not every node of the launch came up')
        group = graph.process_details['pid']        # setsid: the group's leader
        self.assertEqual(os.getpgid(group), group)
        os.killpg(group, signal.SIGINT)
        proc_info.assertWaitForShutdown(process=graph, timeout=300)


@launch_testing.post_shutdown_test()
class TestTheEnd(unittest.TestCase):

    def test_every_node_but_the_simulator_stopped_cleanly(self, proc_info, proc_output,
                                                          graph):
        text = ''.join(io.text.decode(errors='replace') for io in proc_output[graph])
        finished = sorted(re.findall(r'\[(\w+)-\d+\]: process has finished cleanly', text))
        self.assertEqual(finished, sorted(['vision', 'learner', 'wheels', 'ir_link'] * 2),
                         text[-5000:])
        self.assertNotIn('process has died', text)
        self.assertNotIn('Traceback', text)
