"""The views of the world the simulator publishes: what a real robot's driver would report.

Per robot, in its namespace, the standard interfaces of a differential-drive base with a
camera (docs/hardware.md: the driver contract), made from the simulator's state:

* ``camera/image_raw`` (sensor_msgs/Image rgb8) and ``camera/camera_info``
  (sensor_msgs/CameraInfo) with the same stamp and frame ``<ns>/camera`` (the camera's optical
  frame: z forward, x right, y down). The camera is panoramic (cr_sim.camera: column linear
  in bearing, row linear in elevation), which no distortion model of ROS names: the info
  says ``distortion_model: equirectangular`` and its K holds pixels per radian
  (:meth:`cr_sim.camera.CameraConfig.intrinsics`);
* ``odom`` (nav_msgs/Odometry, frame ``<ns>/odom``, child ``<ns>/base_link``): the pose
  integrated from the wheel speeds the robot drove with (:class:`cr_common.diff_drive
  .Odometry`; a collision is drift, as for wheel encoders) and the body twist;
* ``pose`` (geometry_msgs/PoseStamped, frame ``map``): the ground truth.

And for all robots: ``/tf`` (tf2_msgs/TFMessage) with ``map -> <ns>/odom`` (the
simulator's perfect localisation: truth composed with the inverse of the odometry) and
``<ns>/odom -> <ns>/base_link``, with each camera frame (lockstep: one /tf for both robots
per step); ``/tf_static`` (transient local,
once) with ``<ns>/base_link -> <ns>/camera_link -> <ns>/camera`` and ``<ns>/base_link ->
<ns>/ir_port``; ``~/markers`` (visualization_msgs/MarkerArray, transient local, once: the
arena in ``map``, each robot's body and heading in its ``base_link`` and IR cone in its
``ir_port``, frame-locked, so that the viewers move them with /tf: the graph's steps carry
nothing for them). REP-103 axes, REP-105 frames, SI units. The camera image is always
published (the simulator returns it); the camera info, odometry, pose and /tf only while
some subscription listens, as a driver skips what no one reads (``get_subscription_count``;
the odometry is integrated all the same).
"""
import copy
import math

from cr_common.diff_drive import compose, invert, Odometry, Pose2D, yaw_quaternion
from cr_common.node import LATCHED, STEP_QUEUE
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from nav_msgs.msg import Odometry as OdometryMsg
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import ColorRGBA, Header
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

#: The rotation from a body frame (x forward, y left, z up) to an optical frame (z forward,
#: x right, y down), as a quaternion (x, y, z, w).
OPTICAL_ROTATION = (-0.5, 0.5, -0.5, 0.5)
#: The camera image's distortion model (module doc).
DISTORTION_MODEL = 'equirectangular'
#: Segments of an IR cone's arc in the markers.
CONE_SEGMENTS = 8


def wanted(publisher) -> bool:
    """Whether a subscription anywhere (this process's too) listens to ``publisher``."""
    return publisher.get_subscription_count() > 0


def robot_frames(ns: str) -> dict:
    """The frames of the robot in namespace ``ns``: odom, base_link, camera_link, camera (the
    image's optical frame), ir_port.
    """
    prefix = ns.strip('/')
    names = ('odom', 'base_link', 'camera_link', 'camera', 'ir_port')
    return {k: f'{prefix}/{k}' for k in names}


def pose_msg(pose, stamp) -> PoseStamped:
    x, y, yaw = (float(v) for v in pose)
    msg = PoseStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = 'map'
    msg.pose.position.x, msg.pose.position.y = x, y
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    return msg


def odometry_msg(pose: Pose2D, twist, frames: dict, stamp) -> OdometryMsg:
    """The Odometry of a robot with ``frames`` (robot_frames): ``pose`` in its odom frame,
    ``twist`` (linear x m/s, angular z rad/s) in its base_link.
    """
    o = OdometryMsg(header=Header(stamp=stamp, frame_id=frames['odom']),
                    child_frame_id=frames['base_link'])
    o.pose.pose.position.x, o.pose.pose.position.y = pose.x, pose.y
    q = o.pose.pose.orientation
    q.x, q.y, q.z, q.w = yaw_quaternion(pose.yaw)
    o.twist.twist.linear.x, o.twist.twist.angular.z = twist
    return o


def transform(parent: str, child: str, stamp, xyz=(0.0, 0.0, 0.0),
              rotation=(0.0, 0.0, 0.0, 1.0)) -> TransformStamped:
    """``child``'s pose in ``parent``: translation ``xyz`` (m), rotation (x, y, z, w)."""
    t = TransformStamped(header=Header(stamp=stamp, frame_id=parent), child_frame_id=child)
    t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = (
        float(v) for v in xyz)
    r = t.transform.rotation
    r.x, r.y, r.z, r.w = (float(v) for v in rotation)
    return t


def planar(parent: str, child: str, stamp, pose: Pose2D) -> TransformStamped:
    return transform(parent, child, stamp, (pose.x, pose.y, 0.0), yaw_quaternion(pose.yaw))


def camera_info_msg(camera, frame: str) -> CameraInfo:
    """The CameraInfo of the camera model ``camera`` (cr_sim.camera.CameraConfig), unstamped."""
    ku, kv, cu, cv = camera.intrinsics()
    return CameraInfo(header=Header(frame_id=frame), width=camera.width, height=camera.height,
                      distortion_model=DISTORTION_MODEL, d=[],
                      k=[ku, 0.0, cu, 0.0, kv, cv, 0.0, 0.0, 1.0],
                      r=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                      p=[ku, 0.0, cu, 0.0, 0.0, kv, cv, 0.0, 0.0, 0.0, 1.0, 0.0])


def stamped_info(info: CameraInfo, stamp) -> CameraInfo:
    """``info`` (a camera's fixed CameraInfo) stamped ``stamp``: a new message, since a
    published one is never changed (cr_common.intra); the arrays are shared, they never
    change either.
    """
    out = copy.copy(info)
    out.header = Header(stamp=stamp, frame_id=info.header.frame_id)
    return out


class RobotViews:
    """One robot's camera, odometry and ground truth, published as its driver would."""

    def __init__(self, node, ns: str, task):
        self.frames = robot_frames(ns)
        self.image_pub = node.create_publisher(Image, f'{ns}/camera/image_raw', STEP_QUEUE)
        self.info_pub = node.create_publisher(CameraInfo, f'{ns}/camera/camera_info',
                                              STEP_QUEUE)
        self.pose_pub = node.create_publisher(PoseStamped, f'{ns}/pose', STEP_QUEUE)
        self.odom_pub = node.create_publisher(OdometryMsg, f'{ns}/odom', STEP_QUEUE)
        self.info = camera_info_msg(task.camera, self.frames['camera'])
        self.odometry = Odometry(task.world.wheel_base)

    def drive(self, right: float, left: float, dt: float) -> None:
        self.odometry.drive(right, left, dt)

    def publish(self, image, pose, stamp, transforms: bool = True) -> tuple[Image, list]:
        """The robot's image (rgb8) and its camera info, odometry and ground-truth pose, all
        stamped ``stamp``; returns the image message and (``transforms``) the robot's /tf
        transforms.
        A message no one subscribes to is not made (as a driver skips it: the odometry is
        integrated all the same).
        """
        h, w = image.shape[:2]
        msg = Image(header=Header(stamp=stamp, frame_id=self.frames['camera']), height=h,
                    width=w, encoding='rgb8', is_bigendian=0, step=3 * w, data=image.tobytes())
        self.image_pub.publish(msg)
        if wanted(self.info_pub):
            self.info_pub.publish(stamped_info(self.info, stamp))
        truth = Pose2D(*(float(v) for v in pose))
        if wanted(self.pose_pub):
            self.pose_pub.publish(pose_msg(truth, stamp))
        odom = self.odometry.pose
        if wanted(self.odom_pub):
            self.odom_pub.publish(odometry_msg(odom, self.odometry.twist, self.frames, stamp))
        if not transforms:
            return msg, []
        f = self.frames
        return msg, [planar('map', f['odom'], stamp, compose(truth, invert(odom))),
                     planar(f['odom'], f['base_link'], stamp, odom)]


class WorldViews:
    """The robots' views, /tf, /tf_static and the markers of the world."""

    def __init__(self, node, namespaces, task, markers: bool):
        self.robots = [RobotViews(node, ns, task) for ns in namespaces]
        self.tf_pub = node.create_publisher(TFMessage, '/tf', STEP_QUEUE)
        self.pending_tf = []
        static = node.create_publisher(TFMessage, '/tf_static', LATCHED)
        cam, ir = task.camera, task.ir
        now = node.get_clock().now().to_msg()
        transforms = []
        for r in self.robots:
            f = r.frames
            transforms += [
                transform(f['base_link'], f['camera_link'], now, (0.0, 0.0, cam.camera_height)),
                transform(f['camera_link'], f['camera'], now, rotation=OPTICAL_ROTATION),
                transform(f['base_link'], f['ir_port'], now,
                          (ir.forward_offset, -ir.right_offset, 0.5 * cam.body_height))]
        static.publish(TFMessage(transforms=transforms))
        self.marker_pub = None
        if markers:          # never changes: published once, latched (module doc)
            self.marker_pub = node.create_publisher(MarkerArray, '~/markers', LATCHED)
            self.marker_pub.publish(world_markers(task, namespaces))

    def publish(self, i: int, image, pose, stamp, tf: bool = True) -> Image:
        """Robot i's views (RobotViews.publish) and, with ``tf``, its /tf; without, its
        transforms wait for :meth:`publish_tf` (one /tf for both robots of a lockstep step:
        one message fewer per step for every subscriber and the recorder).
        """
        msg, transforms = self.robots[i].publish(image, pose, stamp, wanted(self.tf_pub))
        self.pending_tf += transforms
        if tf:
            self.publish_tf()
        return msg

    def publish_tf(self) -> None:
        if self.pending_tf:
            self.tf_pub.publish(TFMessage(transforms=self.pending_tf))
            self.pending_tf = []


def world_markers(task, namespaces) -> MarkerArray:
    """The arena's walls (in ``map``), and each robot's body and heading (in its
    ``base_link``) and its IR port's emission cone (in its ``ir_port``): frame-locked, so that
    RViz and Foxglove move them with /tf, and the array never changes (published once).
    """
    world, cam, ir = task.world, task.camera, task.ir
    grey, body = ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0), ColorRGBA(r=0.8, g=0.8, b=0.8, a=1.0)
    red, cone = ColorRGBA(r=0.9, g=0.1, b=0.1, a=1.0), ColorRGBA(r=0.9, g=0.6, b=0.1, a=0.35)
    size = world.arena_size
    walls = Marker(header=Header(frame_id='map'), ns='arena', id=0, type=Marker.LINE_STRIP,
                   color=grey, frame_locked=True,
                   points=[Point(x=x, y=y) for x, y in ((0, 0), (size, 0), (size, size),
                                                        (0, size), (0, 0))])
    walls.scale.x = 0.02
    walls.pose.orientation.w = 1.0
    out = [walls]
    half = ir.emit_half_angle
    rim = [Point(x=ir.max_range * math.cos(a), y=ir.max_range * math.sin(a))
           for a in (-half + 2.0 * half * k / CONE_SEGMENTS for k in range(CONE_SEGMENTS + 1))]
    for i, ns in enumerate(namespaces):
        f = robot_frames(ns)
        base = Header(frame_id=f['base_link'])
        m = Marker(header=base, ns='robots', id=i, type=Marker.CYLINDER, color=body,
                   frame_locked=True)
        m.pose.position.z = 0.5 * cam.body_height
        m.pose.orientation.w = 1.0
        m.scale.x = m.scale.y = 2.0 * world.body_radius
        m.scale.z = cam.body_height
        heading = Marker(header=base, ns='headings', id=i, type=Marker.ARROW, color=red,
                         frame_locked=True)
        heading.pose.position.z = cam.body_height
        heading.pose.orientation.w = 1.0
        heading.scale.x, heading.scale.y, heading.scale.z = world.body_radius * 1.5, 0.02, 0.02
        fan = Marker(header=Header(frame_id=f['ir_port']), ns='ir_cones', id=i,
                     type=Marker.TRIANGLE_LIST, color=cone, frame_locked=True)
        fan.pose.orientation.w = 1.0
        fan.scale.x = fan.scale.y = fan.scale.z = 1.0
        apex = Point()
        for a, b in zip(rim, rim[1:]):
            fan.points += [apex, a, b]
        out += [m, heading, fan]
    return MarkerArray(markers=out)
