"""vision: camera image -> colour blobs and the paper's visual state, for one robot.

Subscribes ``camera/image_raw`` (sensor_msgs/Image, rgb8); publishes ``vision/blobs``
(cr_interfaces/Blobs) and ``vision/state`` (cr_interfaces/VisualState), both stamped with the
image's stamp. The work is :func:`cr_vision.blobs.extract_blobs` and
:func:`cr_vision.visual_state.state_from_blobs`; this file only wires them to topics.

An image of the wrong encoding, shape or camera frame (``header.frame_id`` other than
``camera_frame``: a frame from the wrong robot) is rejected and counted on ``/diagnostics``.

    ros2 run cr_vision vision --ros-args -r __ns:=/cr1 -p a0:=261.0
"""
import math
import sys

from cr_common.node import float_param, GraphNode, param, run, STEP_QUEUE
from cr_interfaces.msg import Blob as BlobMsg
from cr_interfaces.msg import Blobs, VisualState
from cr_vision.blobs import BlobConfig, extract_blobs
from cr_vision.visual_state import state_from_blobs
import numpy as np
from sensor_msgs.msg import Image


class VisionNode(GraphNode):

    def __init__(self):
        super().__init__('vision')
        self.a0 = float_param(self, 'a0', 261.0, 1e-3, 1e9,
                              'px, size mapping constant of s = exp(-area / a0), per robot')
        fov = float_param(self, 'fov', math.pi, 1e-3, 2 * math.pi,
                          'rad, horizontal field of view of the camera image')
        frame = param(self, 'camera_frame', '',
                      "expected header.frame_id of the images ('' = <namespace>/camera)")
        self.blob_config = BlobConfig(fov=fov)
        self.camera_frame = frame or f'{self.get_namespace().strip("/")}/camera'.lstrip('/')
        self.counters = {'images': 0, 'rejected_encoding': 0, 'rejected_shape': 0,
                         'rejected_frame': 0}
        self.blobs_pub = self.create_publisher(Blobs, 'vision/blobs', STEP_QUEUE)
        self.state_pub = self.create_publisher(VisualState, 'vision/state', STEP_QUEUE)
        self.create_subscription(Image, 'camera/image_raw', self.on_image, STEP_QUEUE)

    def reject(self, reason: str, detail: str) -> None:
        self.counters[f'rejected_{reason}'] += 1
        self.get_logger().warn(f'image rejected ({reason}): {detail}',
                               throttle_duration_sec=5.0)

    def on_image(self, msg: Image) -> None:
        if msg.header.frame_id != self.camera_frame:
            return self.reject('frame', f'frame_id {msg.header.frame_id!r}, expected '
                                        f'{self.camera_frame!r}')
        if msg.encoding != 'rgb8':
            return self.reject('encoding', f'encoding {msg.encoding!r}, expected rgb8')
        h, w, step = msg.height, msg.width, msg.step
        if h < 1 or w < 1 or step < 3 * w or len(msg.data) != h * step:
            return self.reject('shape', f'{w}x{h}, step {step}, {len(msg.data)} bytes')
        image = np.frombuffer(msg.data, np.uint8).reshape(h, step)[:, :3 * w].reshape(h, w, 3)
        blobs = extract_blobs(image, self.blob_config)
        state = state_from_blobs(blobs, self.a0)
        self.counters['images'] += 1
        self.blobs_pub.publish(Blobs(header=msg.header, blobs=[
            BlobMsg(kind=int(b.feature), bearing=float(b.bearing), area=float(b.area),
                    centroid_x=float(b.cx), centroid_y=float(b.cy)) for b in blobs]))
        self.state_pub.publish(VisualState(
            header=msg.header, feature=int(state.feature), angle=float(state.angle),
            size=float(state.size), bearing=float(state.bearing), area=float(state.area)))


def main(args=None):
    return run(VisionNode, args)


if __name__ == '__main__':
    sys.exit(main())
