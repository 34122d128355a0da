"""SIMULATION_A0 is what the calibration gives for the default camera."""
import math

import numpy as np

from cr_sim.camera import (SIMULATION_A0, CameraConfig, analytic_visual_state, calibrate_a0)


def test_recalibration_reproduces_simulation_a0_within_1_percent():
    a0 = calibrate_a0(CameraConfig(a0=None))
    assert abs(a0 - SIMULATION_A0) <= 0.01 * SIMULATION_A0, a0
    assert CameraConfig().a0 == SIMULATION_A0


def test_calibrated_size_at_reference_distances():
    cfg = CameraConfig()
    def size(d):
        # average over sub-pixel phases (single images quantize)
        vals = [analytic_visual_state(np.array(((1.0, 1.25, k * 0.004), (1.0 + d, 1.25, math.pi))),
                                      0, cfg).size for k in range(5)]
        return sum(vals) / len(vals)
    assert abs(size(0.9) - 0.6) < 0.03
    assert abs(size(0.63) - 0.35) < 0.05  # docs/paper.md: 0.35 ~ 0.63 m
    assert size(0.5) < size(0.7) < size(1.1) < size(1.5)
