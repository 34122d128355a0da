"""vision: camera image -> colour blobs and the paper's visual state, for one robot.

Subscribes ``camera/image_raw`` (sensor_msgs/Image, rgb8); publishes ``vision/blobs``
(cr_interfaces/Blobs) and ``vision/state`` (cr_interfaces/VisualState), both stamped with the
image's stamp. The work is :func:`cr_vision.blobs.extract_blobs` and
:func:`cr_vision.visual_state.state_from_blobs`; this file only wires them to topics.

An image is checked before it is looked at (:func:`cr_common.validate.validate_image`), and
a refused one is counted on ``/diagnostics`` as ``rejected_<why>``: another robot's camera
frame (``header.frame_id`` other than ``camera_frame``: ``frame``), an encoding other than
rgb8 (``encoding``), a size, row step and data that disagree (``shape``), more than
``max_pixels`` pixels (``size``), a stamp malformed (``stamp``) or more than
``future_tolerance`` ahead of the node's clock (``future``).

It also takes ``camera/camera_info`` (sensor_msgs/CameraInfo, docs/hardware.md) and checks it
against the images (:func:`cr_common.validate.validate_camera_info`): a CameraInfo of another
frame, of another size than the latest image, or with intrinsics not finite or fx, fy <= 0
is refused and counted as ``rejected_camera_info``; the latest accepted one is kept
(``camera_info_ok`` on /diagnostics). The bearings come from the columns and ``fov`` (the
panoramic model, whose K the simulator publishes), not from the info.

A colony robot's vision (``mode:=colony``, docs/evolution.md) publishes instead
``colony/sight`` (cr_interfaces/ColonySight, the image's stamp): the robot it sees (face,
else LED) and the battery pack it sees, :func:`cr_vision.colony_sight.colony_sight` with
``a0`` and ``pack_a0`` (the pack's size constant).

    ros2 run cr_vision vision --ros-args -r __ns:=/cr1 -p a0:=261.0
"""
import math
import sys

from cr_common.node import float_param, GraphNode, int_param, param, run, STEP_QUEUE
from cr_common.validate import (CAMERA_INFO_REASONS, IMAGE_REASONS, validate_camera_info,
                                validate_frame, validate_image, validate_stamp)
from cr_interfaces.msg import Blob as BlobMsg
from cr_interfaces.msg import Blobs, ColonySight, VisualState
from cr_vision.blobs import BlobConfig, extract_blobs, warm_up
from cr_vision.colony_sight import colony_sight
from cr_vision.visual_state import state_from_blobs
import numpy as np
from sensor_msgs.msg import CameraInfo, Image


class VisionNode(GraphNode):

    def __init__(self, **kwargs):
        super().__init__('vision', **kwargs)
        self.a0 = float_param(self, 'a0', 261.0, 1e-3, 1e9,
                              'px, size mapping constant of s = exp(-area / a0), per robot')
        fov = float_param(self, 'fov', math.pi, 1e-3, 2 * math.pi,
                          'rad, horizontal field of view of the camera image')
        self.colony = param(self, 'mode', 'mating', 'mating (vision/state) or colony '
                            '(colony/sight: the robot and the pack seen)',
                            ('mating', 'colony')) == 'colony'
        self.pack_a0 = float_param(self, 'pack_a0', 261.0, 1e-3, 1e9,
                                   "px, a colony's battery pack's size mapping constant")
        self.max_pixels = int_param(self, 'max_pixels', 1 << 20, 1, 1 << 26,
                                    'the largest image looked at (pixels; the camera: 19200)')
        self.future_tolerance = self.declare_future_tolerance('an image')
        self.blob_config = BlobConfig(fov=fov)
        self.camera_frame = self.declare_camera_frame('images')
        self.counters = {'images': 0, 'camera_info_ok': 0}
        reasons = (*IMAGE_REASONS, *CAMERA_INFO_REASONS)
        self.counters.update({f'rejected_{why}': 0 for why in reasons})
        self.image_size = None        # (width, height) of the latest image taken
        self.camera_info = None       # the latest CameraInfo that matched them
        if self.colony:
            self.sight_pub = self.create_publisher(ColonySight, 'colony/sight', STEP_QUEUE)
        else:
            self.blobs_pub = self.create_publisher(Blobs, 'vision/blobs', STEP_QUEUE)
            self.state_pub = self.create_publisher(VisualState, 'vision/state', STEP_QUEUE)
        self.create_subscription(Image, 'camera/image_raw', self.on_image, STEP_QUEUE)
        self.create_subscription(CameraInfo, 'camera/camera_info', self.on_camera_info,
                                 STEP_QUEUE)
        warm_up(self.blob_config, self.a0)       # its first frames on time (blobs.warm_up)

    def on_camera_info(self, msg: CameraInfo) -> None:
        """Kept when it describes the images (module doc), else refused and counted."""
        size = self.image_size or (msg.width, msg.height)     # before the first image
        why = ('camera_info' if validate_frame(msg.header, self.camera_frame) else None) or \
            validate_camera_info(msg, *size)
        if why is not None:
            return self.reject(why, f'camera info of frame {msg.header.frame_id!r}, '
                                    f'{msg.width}x{msg.height} (images {size[0]}x{size[1]}), '
                                    f'K {list(msg.k)}')
        self.camera_info = msg
        self.counters['camera_info_ok'] = 1

    def on_image(self, msg: Image) -> None:
        why = (validate_frame(msg.header, self.camera_frame)
               or validate_image(msg, self.max_pixels)
               or validate_stamp(msg.header.stamp, self.clock_ns(),
                                 self.future_tolerance))
        if why is not None:
            return self.reject(why, f'image of frame {msg.header.frame_id!r} (expected '
                                    f'{self.camera_frame!r}), {msg.encoding!r}, {msg.width}x'
                                    f'{msg.height}, step {msg.step}, {len(msg.data)} bytes')
        h, w, step = msg.height, msg.width, msg.step
        self.image_size = (w, h)
        image = np.frombuffer(msg.data, np.uint8).reshape(h, step)[:, :3 * w].reshape(h, w, 3)
        if self.colony:
            self.counters['images'] += 1
            sight = colony_sight(image, self.a0, self.pack_a0, self.blob_config)
            self.sight_pub.publish(ColonySight(
                header=msg.header, feature=sight.feature, angle=sight.angle, size=sight.size,
                battery_seen=sight.pack_seen, battery_angle=sight.pack_angle,
                battery_size=sight.pack_size))
            return
        blobs = extract_blobs(image, self.blob_config)
        state = state_from_blobs(blobs, self.a0)
        self.counters['images'] += 1
        # the state first: the learner waits for it, nothing waits for the blobs
        self.state_pub.publish(VisualState(
            header=msg.header, feature=int(state.feature), angle=float(state.angle),
            size=float(state.size), bearing=float(state.bearing), area=float(state.area)))
        self.blobs_pub.publish(Blobs(header=msg.header, blobs=[
            BlobMsg(kind=int(b.feature), bearing=float(b.bearing), area=float(b.area),
                    centroid_x=float(b.cx), centroid_y=float(b.cy)) for b in blobs]))


def main(args=None):
    return run(VisionNode, args)


if __name__ == '__main__':
    sys.exit(main())
