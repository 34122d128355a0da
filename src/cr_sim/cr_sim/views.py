"""The views of the world the simulator publishes: the messages made from its state."""
import math

from geometry_msgs.msg import PoseStamped


def pose_msg(pose, stamp) -> PoseStamped:
    x, y, yaw = (float(v) for v in pose)
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = 'map'
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg
