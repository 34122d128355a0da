"""cr_sim.views: the standard messages made from the simulator's state (no node needed)."""
import math

from cr_sim.camera import DEFAULT_CAMERA
from cr_sim.config import defaults
from cr_sim.views import camera_info_msg, robot_frames, world_markers
import pytest
from visualization_msgs.msg import Marker


def test_camera_info_holds_the_panoramic_models_intrinsics():
    info = camera_info_msg(DEFAULT_CAMERA, 'cr1/camera')
    assert (info.width, info.height) == (160, 120)
    assert info.header.frame_id == 'cr1/camera'
    assert info.distortion_model == 'equirectangular'
    ku, kv, cu, cv = DEFAULT_CAMERA.intrinsics()
    assert ku == pytest.approx(160 / math.pi) and kv == pytest.approx(120 / (math.pi / 3))
    assert list(info.k) == [ku, 0.0, cu, 0.0, kv, cv, 0.0, 0.0, 1.0]
    assert (cu, cv) == (79.5, 59.5)


def test_frames_follow_rep_105_per_namespace():
    assert robot_frames('/cr2') == {'odom': 'cr2/odom', 'base_link': 'cr2/base_link',
                                    'camera_link': 'cr2/camera_link', 'camera': 'cr2/camera',
                                    'ir_port': 'cr2/ir_port'}


def test_markers_show_the_arena_the_robots_and_their_ir_cones_in_their_frames():
    task = defaults().task('rendered')
    markers = world_markers(task, ['/cr1', '/cr2']).markers
    kinds = sorted((m.ns, m.type) for m in markers)
    assert kinds == sorted([('arena', Marker.LINE_STRIP)] + [
        (ns, t) for ns, t in (('robots', Marker.CYLINDER), ('headings', Marker.ARROW),
                              ('ir_cones', Marker.TRIANGLE_LIST)) for _ in range(2)])
    frames = {(m.ns, m.id): m.header.frame_id for m in markers}
    assert frames == {('arena', 0): 'map', ('robots', 0): 'cr1/base_link',
                      ('headings', 0): 'cr1/base_link', ('ir_cones', 0): 'cr1/ir_port',
                      ('robots', 1): 'cr2/base_link', ('headings', 1): 'cr2/base_link',
                      ('ir_cones', 1): 'cr2/ir_port'}
    assert all(m.frame_locked for m in markers)        # the viewers move them with /tf
    cone = next(m for m in markers if m.ns == 'ir_cones')
    bearings = [math.atan2(p.y, p.x) for p in cone.points if (p.x, p.y) != (0.0, 0.0)]
    assert max(abs(b) for b in bearings) == pytest.approx(task.ir.emit_half_angle)
