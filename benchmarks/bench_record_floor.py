"""What recording a lockstep step costs at the least in Python, beside the step itself.

Issue 21 asks, composed, for >= 1000 recorded steps/s with a recording overhead <= 10 %: at
most about 100 us of recording per step. This prints the floor of that cost, measured on the
messages of a real step:

1. one seeded lockstep run, composed, plain then recorded (``bench_graph_recording.one_run``):
   its steps/s, and from them the wall time per step and the overhead;
2. from the recorded bag, every message of the trial phase decoded back into its object
   (the workspace's message classes), grouped by step (log time = the step's sim stamp);
3. per step, the CPU time of this thread (the writer's compression thread runs on the other
   core, as in the graph) of the two things the recorder cannot skip, each message once, in
   this process with nothing else running: its CDR bytes (``cr_common.cdr.serializer``, what
   ``cr_common.intra`` hands a raw reader) and its write into a bag
   (``cr_bag.writer.SequentialWriter.write``, zstd chunks compressed by the writer's thread);
   and the time of making the step's messages that exist only for a listener such as the
   recorder (odometry, ground-truth pose, /tf: ``cr_sim.views``), with the sim's own
   functions.

The floor is what recording would cost with every other part of it (the delivery, the
recorder's callback, the middleware) free; the run shows what it costs in the graph.

    source install/setup.bash
    python benchmarks/bench_record_floor.py [--trials 15] [--repeats 3]
"""
import argparse
import os
from pathlib import Path
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def step_groups(bag: Path) -> tuple[list[list[tuple[str, object]]], dict]:
    """The messages of each step of the trial phase, decoded: lists of (topic, message), from
    one camera image of /cr1 to the next, in the bag's order; and each topic's type name.
    """
    from cr_bag.reader import open_bag
    from cr_bag.schema import full_type_name
    from cr_bag.discovery import import_message_type
    from rclpy.serialization import deserialize_message

    reader = open_bag(bag)
    names = {t.name: full_type_name(t.type) for t in reader.get_all_topics_and_types()}
    types = {topic: import_message_type(name) for topic, name in names.items()}
    steps = [[]]
    while reader.has_next():
        topic, data, _ = reader.read_next()
        if topic == '/cr1/camera/image_raw':
            steps.append([])
        steps[-1].append((topic, deserialize_message(data, types[topic])))
    reader.close()
    return steps[len(steps) // 10:-1], names    # past the start-up, before the end


def time_floor(steps, names: dict, repeats: int) -> dict:
    """Microseconds per step of serializing and of writing the messages of ``steps``
    (medians of ``repeats``).
    """
    from cr_bag.schema import MESSAGE_ENCODING, StorageOptions, TopicMetadata
    from cr_bag.writer import SequentialWriter
    from cr_common.cdr import serializer

    serialize, write = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as d:
            writer = SequentialWriter()
            writer.open(StorageOptions(os.path.join(d, 'bag')))
            topics = {(topic, type(msg)) for group in steps for topic, msg in group}
            for topic in sorted({topic for topic, _ in topics}):
                writer.create_topic(TopicMetadata(0, topic, names[topic], MESSAGE_ENCODING, []))
            makers = {cls: serializer(cls) for _, cls in topics}
            made = wrote = 0.0
            for i, group in enumerate(steps):     # as the recorder: a step's bytes, then out
                start = time.thread_time()
                data = [(topic, makers[type(msg)](msg)) for topic, msg in group]
                middle = time.thread_time()
                for topic, raw in data:
                    writer.write(topic, raw, i, i)
                made, wrote = made + middle - start, wrote + time.thread_time() - middle
            start = time.thread_time()
            writer.flush()
            wrote += time.thread_time() - start
            serialize.append(made / len(steps))
            write.append(wrote / len(steps))
            writer.close()
    return {'messages': statistics.mean(len(g) for g in steps),
            'serialize_us': statistics.median(serialize) * 1e6,
            'write_us': statistics.median(write) * 1e6}


def time_views(repeats: int, n: int = 2000) -> float:
    """Microseconds per lockstep step of making the messages only a listener asks for: both
    robots' odometry and pose, and the step's /tf (cr_sim.views, as the simulator makes them).
    """
    from builtin_interfaces.msg import Time
    from cr_common.diff_drive import compose, invert, Pose2D
    from cr_sim import views
    from tf2_msgs.msg import TFMessage

    stamp = Time(sec=12, nanosec=400_000_000)
    frames = [views.robot_frames(ns) for ns in ('cr1', 'cr2')]
    truth, odom = Pose2D(0.8, 1.1, 0.4), Pose2D(0.7, 1.0, 0.5)

    def one_step():
        transforms = []
        for f in frames:
            views.pose_msg(truth, stamp)
            views.odometry_msg(odom, (0.1, 0.2), f, stamp)
            transforms += [views.planar('map', f['odom'], stamp, compose(truth, invert(odom))),
                           views.planar(f['odom'], f['base_link'], stamp, odom)]
        TFMessage(transforms=transforms)

    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n):
            one_step()
        runs.append((time.perf_counter() - start) / n)
    return statistics.median(runs) * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--trials', type=int, default=15)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    from bench_graph_recording import one_run
    from cr_common.processes import claim_domain_id

    _domain, _lock = claim_domain_id()
    rates = {False: [], True: []}
    with tempfile.TemporaryDirectory() as d:
        for r in range(args.repeats):
            for record in (False, True):
                result = one_run(Path(d) / f'run{r}{int(record)}', args.trials, args.seed,
                                 record, composed=True)
                rates[record].append(result['steps_per_s'])
                print(f'repeat {r} composed {"recorded" if record else "plain   "}: '
                      f'{result["steps_per_s"]:.1f} steps/s', flush=True)
        steps, names = step_groups(Path(d) / 'run01' / 'bag')
    plain, recorded = (statistics.median(rates[k]) for k in (False, True))
    floor = time_floor(steps, names, args.repeats)
    made = time_views(args.repeats)
    step_us, recorded_us = 1e6 / plain, 1e6 / recorded
    total = floor['serialize_us'] + floor['write_us'] + made
    print(f'\ncomposed lockstep, {args.trials} trials (seed {args.seed}), medians of '
          f'{args.repeats}:')
    print(f'  plain    {plain:7.1f} steps/s = {step_us:6.0f} us a step')
    print(f'  recorded {recorded:7.1f} steps/s = {recorded_us:6.0f} us a step: recording '
          f'{recorded_us - step_us:.0f} us a step (+{100 * (recorded_us / step_us - 1):.0f} %)')
    print(f'\nthe floor of recording a step ({floor["messages"]:.1f} messages, '
          f'{len(steps)} steps of that run), in this process alone:')
    print(f'  CDR bytes of every message (cr_common.cdr)  {floor["serialize_us"]:6.1f} us')
    print(f'  writing them into the bag (cr_bag.writer)   {floor["write_us"]:6.1f} us')
    print(f'  making odometry, pose, /tf (cr_sim.views)   {made:6.1f} us')
    print(f'  floor                                       {total:6.1f} us = '
          f'{100 * total / step_us:.0f} % of the plain step')
    print(f'goal (issue 21): <= 10 % overhead, at most {0.1 * step_us:.0f} us of recording a '
          f'step at this plain speed; and >= 1000 steps/s recorded, a recorded step of '
          f'<= 1000 us')
    return 0


if __name__ == '__main__':
    sys.exit(main())
