"""The paper's visual state: priority face > LED > nothing, normalization, camera model."""
import math

from cr_common.observation import (bearing_to_column, Blob, column_to_bearing, Feature,
                                   normalized_angle, NOTHING_SEEN)
from cr_vision.visual_state import normalized_size, paper_state, state_from_blobs, visual_state
import pytest


def blob(feature, bearing, area):
    return Blob(feature, bearing, area, 0.0, 0.0)


def test_face_beats_led_beats_nothing():
    face, led = blob(Feature.FACE, 0.2, 50.0), blob(Feature.LED, -0.3, 500.0)
    assert state_from_blobs([led, face], 100.0).feature == Feature.FACE
    s = state_from_blobs([led], 100.0)
    assert s.feature == Feature.LED and s.bearing == -0.3 and s.area == 500.0
    assert state_from_blobs([], 100.0) is NOTHING_SEEN
    assert not NOTHING_SEEN.visible and math.isnan(NOTHING_SEEN.angle)


def test_largest_blob_of_the_kind_wins():
    s = state_from_blobs([blob(Feature.FACE, 0.1, 10.0), blob(Feature.FACE, -0.4, 80.0)], 100.0)
    assert s.bearing == -0.4


def test_normalization():
    s = state_from_blobs([blob(Feature.FACE, -math.pi / 4, 100.0)], 200.0)
    assert s.angle == pytest.approx(0.25) and s.size == pytest.approx(math.exp(-0.5))
    assert s.angle == normalized_angle(-math.pi / 4) and s.size == normalized_size(100.0, 200.0)
    assert state_from_blobs([blob(Feature.LED, 2.0, 1.0)], 1.0).angle == 1.0  # clipped
    assert normalized_angle(math.pi / 10) == pytest.approx(0.6)


def test_led_a0_and_the_compiled_rule():
    s = state_from_blobs([blob(Feature.LED, 0.0, 10.0)], 100.0, led_a0=10.0)
    assert s.size == pytest.approx(math.exp(-1.0))
    import numpy as np
    out = paper_state(np.array([2]), np.array([0.0]), np.array([0.0]), 1, 5.0, 5.0)
    assert visual_state(*out) == (Feature.FACE, 0.5, 1.0, 0.0, 0.0)
    assert visual_state(*paper_state(np.array([1]), np.array([0.0]), np.array([3.0]), 0, 5.0,
                                     5.0)) is NOTHING_SEEN


def test_bad_a0():
    with pytest.raises(ValueError):
        state_from_blobs([], 0.0)
    with pytest.raises(ValueError):
        normalized_size(1.0, -1.0)


def test_camera_model_roundtrip():
    for c in (0.0, 10.3, 79.5, 159.0):
        bearing = column_to_bearing(c, 160, math.pi)
        assert bearing_to_column(bearing, 160, math.pi) == pytest.approx(c)
    assert column_to_bearing(0.0, 160) < 0 < column_to_bearing(159.0, 160)


def test_visual_state_module_is_opencv_free():
    import ast
    import pathlib

    import cr_vision.visual_state as vs
    tree = ast.parse(pathlib.Path(vs.__file__).read_text())
    names = ({a.name for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
              for a in n.names}
             | {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)})
    assert 'cv2' not in names
