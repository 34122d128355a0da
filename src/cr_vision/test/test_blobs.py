"""OpenCV extraction on synthetic images with known blobs."""
import math

from cr_common.observation import column_to_bearing, Feature
from cr_vision.blobs import BlobConfig, extract_blobs, feature_masks, visual_state_of_image
import numpy as np
import pytest

RED, GREEN, GREY = (220, 30, 30), (40, 220, 60), (128, 128, 128)


def canvas(w=160, h=120, rgb=GREY):
    img = np.empty((h, w, 3), np.uint8)
    img[:] = rgb
    return img


def test_known_rectangles():
    img = canvas()
    img[50:60, 20:40] = RED      # 10 x 20 = 200 px, centroid (29.5, 54.5)
    img[10:13, 100:104] = GREEN  # 3 x 4 = 12 px, centroid (101.5, 11)
    blobs = extract_blobs(img)
    assert [b.feature for b in blobs] == [Feature.FACE, Feature.LED]
    f, led = blobs
    assert (f.area, f.cx, f.cy) == (200.0, 29.5, 54.5)
    assert (led.area, led.cx, led.cy) == (12.0, 101.5, 11.0)
    assert f.bearing == pytest.approx(column_to_bearing(29.5, 160, math.pi)) and f.bearing < 0
    assert led.bearing > 0


def test_several_components_largest_first_and_min_area():
    img = canvas()
    img[0:2, 0:2] = RED
    img[30:40, 30:40] = RED
    img[80:85, 80:85] = RED
    blobs = extract_blobs(img)
    assert [b.area for b in blobs] == [100.0, 25.0, 4.0]
    assert [b.area for b in extract_blobs(img, BlobConfig(min_area=5))] == [100.0, 25.0]


def test_diagonal_pixels_are_one_component():
    img = canvas()
    img[10, 10] = img[11, 11] = GREEN
    assert [b.area for b in extract_blobs(img)] == [2.0]


def test_red_hue_wraps():
    img = canvas()
    img[5:10, 5:10] = (220, 30, 80)   # H ~ 175 (magenta-red)
    img[5:10, 50:55] = (220, 60, 30)  # H ~ 5
    assert [b.feature for b in extract_blobs(img)] == [Feature.FACE, Feature.FACE]


def test_neutral_and_dark_colours_are_ignored():
    img = canvas()
    img[:40] = (176, 176, 170)
    img[40:80] = (120, 112, 104)
    img[80:] = (20, 0, 0)  # very dark red: below min_value
    assert extract_blobs(img) == []
    assert all(not m.any() for m in feature_masks(img).values())


def test_custom_fov_changes_bearing():
    img = canvas()
    img[50:60, 0:10] = GREEN
    b = extract_blobs(img, BlobConfig(fov=math.pi / 2))[0]
    assert b.bearing == pytest.approx(column_to_bearing(4.5, 160, math.pi / 2))


def test_visual_state_of_image():
    img = canvas()
    img[50:60, 75:85] = GREEN
    s = visual_state_of_image(img, a0=100.0)
    assert s.feature == Feature.LED and s.angle == pytest.approx(0.5)
    assert s.size == pytest.approx(math.exp(-1.0))


@pytest.mark.parametrize('bad', [np.zeros((120, 160), np.uint8), np.zeros((120, 160, 4), np.uint8),
                                 np.zeros((120, 160, 3), np.float32),
                                 np.zeros((0, 160, 3), np.uint8), [[0, 0, 0]]])
def test_bad_images_raise(bad):
    with pytest.raises(ValueError):
        extract_blobs(bad)


@pytest.mark.parametrize('kw', [{'red_hue_high': 200}, {'min_saturation': -1}, {'min_area': 0},
                                {'fov': 0.0}, {'green_hue_low': 90}])
def test_config_validation(kw):
    with pytest.raises(ValueError):
        BlobConfig(**kw)
