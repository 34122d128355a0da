"""Recording benchmark: bag size per 1000 control steps, and the recorder node's throughput.

A representative step of the lockstep graph (200 ms): /clock; per robot a 160x120 rgb8
camera image (rendered by cr_sim.camera at moving poses), its Blobs, VisualState, Decision
(12 Q-values), cmd_vel (TwistStamped) and ground-truth pose (PoseStamped); a TrialEvent
every 50 steps.

1. size: the stream written with cr_bag.writer.SequentialWriter (zstd chunks), per 1000 steps;
2. throughput: the same stream published as fast as this process can, over DDS, to a
   ``recorder`` process; received messages and MB per second of the recorder (from the log
   times it stamped), and how many were lost.

    source install/setup.bash && python benchmarks/bench_recording.py [--steps 1000]
"""
import argparse
import math
import os
from pathlib import Path
import signal
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def step_messages(steps: int):
    """Yield, per step, a list of (topic, message object) of a representative graph step."""
    from builtin_interfaces.msg import Time
    from cr_interfaces.msg import Blob, Blobs, Decision, TrialEvent, VisualState
    from cr_sim import camera, world
    from geometry_msgs.msg import PoseStamped, TwistStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Image

    rng = np.random.default_rng(0)
    w = world.World(world.WorldConfig())
    w.reset(0)
    cfg = camera.CameraConfig()
    for k in range(steps):
        t = Time(sec=k // 5, nanosec=(k % 5) * 200_000_000)
        poses = w.poses.copy()
        poses[:, 2] += 0.05 * k            # both robots turn: the images change every step
        poses[0, :2] += 0.002 * math.sin(k / 20)
        w.set_poses(poses)
        out = [('/clock', Clock(clock=t))]
        for i, ns in enumerate(('/cr1', '/cr2')):
            img = camera.render(w, i, cfg, 0, 0, k)
            out.append((f'{ns}/camera/image_raw', Image(
                header=_header(t, f'cr{i + 1}/camera'), height=img.shape[0], width=img.shape[1],
                encoding='rgb8', step=img.shape[1] * 3, data=img.tobytes())))
            out.append((f'{ns}/vision/blobs', Blobs(header=_header(t), blobs=[
                Blob(kind=2, bearing=0.1, area=200.0, centroid_x=80.0, centroid_y=60.0),
                Blob(kind=1, bearing=0.12, area=30.0, centroid_x=82.0, centroid_y=50.0)])))
            out.append((f'{ns}/vision/state', VisualState(header=_header(t), feature=2,
                                                          angle=0.52, size=0.4, bearing=0.1,
                                                          area=200.0)))
            out.append((f'{ns}/learner/decision', Decision(
                header=_header(t), trial=k // 50, step=k, action=k % 9, option=-1,
                learning=True, beta=1.0 + k / 1000, q_values=list(rng.normal(size=12)),
                td_error=float(rng.normal()), reward=0.0)))
            cmd = TwistStamped(header=_header(t, f'cr{i + 1}/base_link'))
            cmd.twist.linear.x, cmd.twist.angular.z = 0.0, -0.2
            out.append((f'{ns}/cmd_vel', cmd))
            pose = PoseStamped(header=_header(t, 'map'))
            pose.pose.position.x, pose.pose.position.y = float(poses[i, 0]), float(poses[i, 1])
            out.append((f'{ns}/pose', pose))
        if k % 50 == 49:
            out.append(('/trial_event', TrialEvent(header=_header(t), kind=2, trial=k // 50)))
        yield out


def _header(t, frame=''):
    from std_msgs.msg import Header
    return Header(stamp=t, frame_id=frame)


def type_of(msg) -> str:
    module = type(msg).__module__.split('.')[0]
    return f'{module}/msg/{type(msg).__name__}'


def bench_size(steps: int, tmp: Path) -> dict:
    from cr_bag.schema import qos_profile, StorageOptions, TopicMetadata
    from cr_bag.writer import SequentialWriter
    from rclpy.serialization import serialize_message
    stream = [[(topic, type_of(m), serialize_message(m)) for topic, m in msgs]
              for msgs in step_messages(steps)]
    raw = sum(len(d) for msgs in stream for _, _, d in msgs)
    n = sum(len(msgs) for msgs in stream)
    t0 = time.perf_counter()
    with SequentialWriter() as w:
        w.open(StorageOptions(str(tmp / 'size')))
        for k, msgs in enumerate(stream):
            for topic, type_name, data in msgs:
                w.create_topic(TopicMetadata(0, topic, type_name, 'cdr', [qos_profile()]))
                w.write(topic, data, k * 200_000_000)
    wall = time.perf_counter() - t0
    size = sum(f.stat().st_size for f in (tmp / 'size').iterdir())
    return {'steps': steps, 'messages': n, 'raw_MB': raw / 1e6, 'bag_MB': size / 1e6,
            'bag_MB_per_1000_steps': size / 1e6 * 1000 / steps,
            'writer_steps_per_s': steps / wall, 'writer_msgs_per_s': n / wall}


def bench_recorder(steps: int, tmp: Path) -> dict:
    from cr_bag.reader import open_bag
    from cr_common.processes import claim_domain_id, ProcessGroup, ros_args
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile

    _domain, _lock = claim_domain_id()
    stream = list(step_messages(steps))
    out = tmp / 'recorded'
    with ProcessGroup(tmp / 'logs') as group:
        group.start('recorder', 'cr_bag', 'recorder', ros_args(params={
            'output': str(out), 'discovery_period': 0.1,
            'exclude': ['/rosout', '/parameter_events']}))
        rclpy.init()
        node = Node('bench_publisher')
        pubs = {}
        for topic, m in stream[0] + [x for x in stream[49] if x[0] == '/trial_event']:
            pubs[topic] = node.create_publisher(type(m), topic, QoSProfile(depth=1000))
        deadline = time.monotonic() + 60
        while any(p.get_subscription_count() < 1 for p in pubs.values()):
            assert time.monotonic() < deadline, group.log_text('recorder')
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.5)
        t0 = time.perf_counter()
        sent = 0
        for msgs in stream:
            for topic, m in msgs:
                pubs[topic].publish(m)
                sent += 1
        publish_wall = time.perf_counter() - t0
        for p in pubs.values():
            p.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
        time.sleep(1.0)
        group.kill('recorder', signal.SIGINT)
        node.destroy_node()
        rclpy.shutdown()
    times, cdr_bytes = [], 0
    reader = open_bag(out)
    while reader.has_next():
        _, data, log_time = reader.read_next()
        times.append(log_time)
        cdr_bytes += len(data)
    recorded = len(times)
    span = (max(times) - min(times)) / 1e9 if times else math.nan
    size = sum(f.stat().st_size for f in out.iterdir())
    return {'sent': sent, 'recorded': recorded, 'lost': sent - recorded,
            'publish_wall_s': publish_wall, 'recorder_span_s': span,
            'recorder_msgs_per_s': recorded / span, 'recorder_steps_per_s': steps / span,
            'recorder_MB_per_s': cdr_bytes / 1e6 / span, 'bag_MB': size / 1e6}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--steps', type=int, default=1000)
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory() as d:
        size = bench_size(args.steps, Path(d))
        print(f'stream: {size["messages"]} messages in {size["steps"]} steps '
              f'({size["messages"] / size["steps"]:.1f} per step), '
              f'{size["raw_MB"]:.1f} MB of CDR')
        print(f'bag size: {size["bag_MB_per_1000_steps"]:.2f} MB per 1000 steps '
              f'(zstd chunks; {size["raw_MB"] / size["bag_MB"]:.1f}x smaller than the CDR)')
        print(f'SequentialWriter alone: {size["writer_steps_per_s"]:.0f} steps/s, '
              f'{size["writer_msgs_per_s"]:.0f} msg/s')
        rec = bench_recorder(args.steps, Path(d))
        print(f'recorder node: {rec["recorded"]}/{rec["sent"]} messages recorded '
              f'({rec["lost"]} lost) in {rec["recorder_span_s"]:.2f} s: '
              f'{rec["recorder_msgs_per_s"]:.0f} msg/s, {rec["recorder_steps_per_s"]:.0f} '
              f'steps/s, {rec["recorder_MB_per_s"]:.1f} MB/s of CDR '
              f'(publisher needed {rec["publish_wall_s"]:.2f} s)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
