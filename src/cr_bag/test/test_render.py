"""cr_bag render: trial videos and trajectory pictures of a bag written for the test."""
import math

import cv2
import numpy as np
import pytest
from geometry_msgs.msg import PoseStamped
from rclpy.serialization import serialize_message
from sensor_msgs.msg import Image

from cr_bag import cli
from cr_bag.render import FRAME_SIZE, parse_trials
from cr_bag.schema import StorageOptions, TopicMetadata, qos_profile
from cr_bag.writer import SequentialWriter
from cr_interfaces.msg import Decision, TrialEvent

STEPS = (4, 6, 5)             #: steps of trials 0, 1, 2
STEP_NS = 200_000_000


def stamped(msg, ns):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def grey(k: int, robot: int) -> int:
    """The grey level of robot's camera image at run step k."""
    return 20 + 12 * k + 60 * robot


def write_run(path):
    """Three trials as the graph records them: events, poses, images, decisions."""
    w = SequentialWriter()
    w.open(StorageOptions(str(path)))
    types = {'/trial_event': 'cr_interfaces/msg/TrialEvent'}
    for ns in ('/cr1', '/cr2'):
        types.update({f'{ns}/pose': 'geometry_msgs/msg/PoseStamped',
                      f'{ns}/camera/image_raw': 'sensor_msgs/msg/Image',
                      f'{ns}/learner/decision': 'cr_interfaces/msg/Decision'})
    for topic, type_name in types.items():
        w.create_topic(TopicMetadata(0, topic, type_name, 'cdr', [qos_profile()]))

    def put(topic, msg, ns):
        w.write(topic, serialize_message(msg), ns)

    k = 0
    for trial, steps in enumerate(STEPS):
        put('/trial_event', stamped(TrialEvent(kind=TrialEvent.START, trial=trial),
                                    k * STEP_NS), k * STEP_NS)
        for _ in range(steps):
            t = k * STEP_NS
            for robot, ns in enumerate(('/cr1', '/cr2')):
                pose = stamped(PoseStamped(), t)
                pose.header.frame_id = 'map'
                pose.pose.position.x, pose.pose.position.y = 0.5 + 0.05 * k + robot, 1.0
                yaw = 0.3 * k + math.pi * robot
                pose.pose.orientation.z, pose.pose.orientation.w = math.sin(yaw / 2), \
                    math.cos(yaw / 2)
                put(f'{ns}/pose', pose, t)
                put(f'{ns}/camera/image_raw', stamped(Image(
                    height=120, width=160, encoding='rgb8', step=480,
                    data=bytes([grey(k, robot)]) * (120 * 480)), t), t)
                put(f'{ns}/learner/decision', stamped(Decision(
                    trial=trial, step=k, action=k % 9, option=-1 if k % 2 else 9,
                    beta=1.0 + k, reward=0.0, attempt=robot == 0 and k % 3 == 0), t), t)
            k += 1
        put('/trial_event', stamped(TrialEvent(kind=TrialEvent.END, trial=trial, steps=steps,
                                               truncated=trial == 2), k * STEP_NS),
            k * STEP_NS)
    w.close()


def test_video_has_a_frame_per_step_of_the_trials_drawn(tmp_path, capsys):
    write_run(tmp_path / 'run')
    out = tmp_path / 'video' / 'trials.mp4'
    assert cli.main(['render', str(tmp_path / 'run'), '--trials', '1-2', '--out',
                     str(out)]) == 0
    assert f'{STEPS[1] + STEPS[2]} frames of 800x552' in capsys.readouterr().out
    video = cv2.VideoCapture(str(out))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == STEPS[1] + STEPS[2]
    assert (int(video.get(cv2.CAP_PROP_FRAME_WIDTH)),
            int(video.get(cv2.CAP_PROP_FRAME_HEIGHT))) == FRAME_SIZE == (800, 552)
    frames = []
    while True:
        ok, frame = video.read()
        if not ok:
            break
        frames.append(frame)
    assert len(frames) == STEPS[1] + STEPS[2]
    # each frame shows both robots' images of its own step, beside the arena
    for i, frame in enumerate(frames):
        k = STEPS[0] + i
        for robot in (0, 1):
            patch = frame[robot * 240 + 60:robot * 240 + 200, 520:760].astype(int)
            assert abs(np.median(patch) - grey(k, robot)) < 6, (i, robot)  # mp4v is lossy


def test_pictures_and_bad_arguments(tmp_path, capsys):
    write_run(tmp_path / 'run')
    assert cli.main(['render', str(tmp_path / 'run'), '--png', str(tmp_path / 'png')]) == 0
    names = sorted(p.name for p in (tmp_path / 'png').iterdir())
    assert names == ['trial_0000.png', 'trial_0001.png', 'trial_0002.png']
    picture = cv2.imread(str(tmp_path / 'png' / 'trial_0001.png'))
    assert picture.shape == (508, 480, 3)
    capsys.readouterr()
    assert cli.main(['render', str(tmp_path / 'run'), '--trials', '7-9', '--out',
                     str(tmp_path / 'x.mp4')]) == 1
    err = capsys.readouterr().err
    assert 'no trial in 7-9; the bag has trials 0-2' in err and err.count('\n') == 1
    assert not (tmp_path / 'x.mp4').exists()
    assert parse_trials('3') == (3, 3) and parse_trials('2-5') == (2, 5)
    for bad in ('5-2', 'a-b', '-1'):
        with pytest.raises(ValueError, match='--trials'):
            parse_trials(bad)
    with pytest.raises(SystemExit) as done:
        cli.main(['render', str(tmp_path / 'run'), '--trials', 'x', '--out', 'y.mp4'])
    assert done.value.code == 2
