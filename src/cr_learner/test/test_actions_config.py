"""Table I actions and the Table II configuration."""
import dataclasses
import math

from cr_learner import actions as A
from cr_learner.config import GRID_3X3, LearnerConfig
import pytest


def test_table_i_in_paper_order_and_si_wheels():
    assert A.N_PRIMITIVES == 9 and A.N_OPTIONS == 3 and len(A.ACTION_NAMES) == 12
    assert A.TABLE_I_MM_S[A.ROTATE_LEFT] == (75, -75)          # right wheel first
    assert A.TABLE_I_MM_S[A.CURVE_RIGHT] == (100, 200)
    assert A.wheel_velocities(A.STRAIGHT_BACK) == (-0.15, -0.15)
    assert A.wheel_velocities(A.ROTATE_RIGHT) == (-0.075, 0.075)
    assert A.wheel_velocities(A.STOP_OR_SEND) == (0.0, 0.0)
    assert (A.ROTATE_TO_TARGET, A.MOVE_BACK, A.MOVE_FORWARD) == (9, 10, 11)


@pytest.mark.parametrize('bad', [-1, 9, 11, 1.5, 'x', None, True])
def test_wheel_velocities_refuses_non_primitives(bad):
    with pytest.raises(ValueError):
        A.wheel_velocities(bad)


def test_defaults_are_table_ii_and_notes():
    c = LearnerConfig()
    assert ((c.alpha, c.gamma, c.lam, c.c_beta, c.beta_max, c.k_beta)
            == (0.125, 0.95, 0.4, 0.05, 100.0, 5))
    assert c.n_features == 18 and c.rbf_centres == GRID_3X3 and c.rbf_sigma == 0.25
    assert c.option_timeout == 5 and c.use_macros and c.n_actions == 12
    assert LearnerConfig(use_macros=False).n_actions == 9
    assert c.send_angle_limit == math.pi / 4 and c.rotate_target_half_angle == math.pi / 10
    assert (c.move_back_target, c.move_forward_target) == (0.35, 0.6)
    assert c.rbf_sigmas == (0.25,) * 9


@pytest.mark.parametrize('name,value', [
    ('alpha', 0.0), ('alpha', 1.5), ('alpha', math.nan), ('gamma', -0.1), ('gamma', 1.01),
    ('lam', 2.0), ('lam', math.inf), ('c_beta', -1.0), ('beta_max', 0.5), ('k_beta', 0),
    ('k_beta', 2.5), ('k_beta', True), ('rbf_centres', ()), ('rbf_centres', ((0.5, 1.5),)),
    ('rbf_centres', ((0.5,),)), ('rbf_sigma', 0.0), ('rbf_sigma', -1.0),
    ('rbf_sigma', (0.25, 0.25)),
    ('option_timeout', 0), ('option_timeout', 1.0), ('use_macros', 1), ('role', 'both'),
    ('send_angle_limit', 0.0), ('send_angle_limit', 2.0), ('rotate_target_half_angle', -0.1),
    ('move_back_target', 1.1), ('move_forward_target', -0.01), ('alpha', '0.1'),
])
def test_out_of_range_parameter_is_refused_by_name(name, value):
    with pytest.raises(ValueError, match=name.split('[')[0]):
        LearnerConfig(**{name: value})


def test_config_is_frozen_and_round_trips_through_dict():
    c = LearnerConfig(alpha=0.2, rbf_sigma=tuple([0.3] * 9), role='receiver', use_macros=False)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.alpha = 0.3
    d = c.to_dict()
    import json
    assert LearnerConfig.from_dict(json.loads(json.dumps(d))) == c
    assert LearnerConfig.from_dict({}) == LearnerConfig()
    with pytest.raises(ValueError, match='unknown'):
        LearnerConfig.from_dict({**d, 'epsilon': 0.1})
