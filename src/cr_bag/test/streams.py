"""Numbered test messages (``header.stamp.sec`` = k), made the same in a test and in the
publisher process (publisher_process.py) that sends them.
"""
import numpy as np


def visual_state(k: int):
    """A face state numbered k."""
    from cr_interfaces.msg import VisualState
    msg = VisualState(feature=VisualState.FACE, angle=0.5, size=0.25)
    msg.header.stamp.sec = k
    return msg


def noise_image(k: int):
    """A 160 x 120 rgb8 image of noise (incompressible), numbered k, the same for every k."""
    from sensor_msgs.msg import Image
    rng = np.random.default_rng(k)
    msg = Image(height=120, width=160, encoding='rgb8', step=480,
                data=rng.integers(0, 256, 120 * 480, dtype=np.uint8).tobytes())
    msg.header.stamp.sec = k
    return msg
