"""A0 calibration from images at known distances (synthetic, OpenCV-only)."""
import math

from cr_common.observation import Feature
from cr_vision.calibration import (a0_from_reference_area, calibrate_a0, calibrate_a0_from_areas,
                                   fit_power_law)
from cr_vision.visual_state import normalized_size
import numpy as np
import pytest


def test_power_law_fit_exact():
    d = np.array([0.5, 0.7, 0.9, 1.2])
    k, p = fit_power_law(d, 100.0 * d ** -2)
    assert k == pytest.approx(100.0) and p == pytest.approx(2.0)


def test_a0_gives_reference_size():
    a0 = a0_from_reference_area(120.0, 0.6)
    assert normalized_size(120.0, a0) == pytest.approx(0.6)
    r = calibrate_a0_from_areas([0.6, 0.9, 1.2], [120 * 1.5 ** 2, 120.0, 120 * 0.75 ** 2])
    assert r.a0 == pytest.approx(-120.0 / math.log(0.6)) and r.exponent == pytest.approx(2.0)


def test_calibrate_from_synthetic_images():
    # square red blobs of side 30 px * (0.9 / d): area = 900 (0.9/d)^2
    images, ds = [], []
    for d in (0.5, 0.6, 0.75, 0.9, 1.1, 1.3):
        side = int(round(30 * 0.9 / d))
        img = np.full((120, 160, 3), 128, np.uint8)
        img[10:10 + side, 10:10 + side] = (220, 30, 30)
        images.append(img)
        ds.append(d)
    r = calibrate_a0(images, ds, Feature.FACE)
    assert r.reference_area == pytest.approx(900.0, rel=0.03)
    assert r.a0 == pytest.approx(-900.0 / math.log(0.6), rel=0.03)


def test_calibration_errors():
    with pytest.raises(ValueError):
        fit_power_law([0.9, 0.9], [1.0, 2.0])
    with pytest.raises(ValueError):
        fit_power_law([0.9, -1.0], [1.0, 2.0])
    with pytest.raises(ValueError):
        calibrate_a0([np.zeros((10, 10, 3), np.uint8)], [0.9, 1.0])
    blank = np.zeros((10, 10, 3), np.uint8)
    with pytest.raises(ValueError):  # nothing seen
        calibrate_a0([blank, blank], [0.9, 1.0])
    with pytest.raises(ValueError):
        a0_from_reference_area(10.0, 1.5)
