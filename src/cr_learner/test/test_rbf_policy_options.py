"""eqs (1), (2), (6), (7) and the three options, against hand-computed numbers."""
import math

from cr_common.observation import Feature
from cr_learner import actions as A
from cr_learner.config import LearnerConfig
from cr_learner.options import can_start, option_ends, option_policy, option_terminates
from cr_learner.policy import beta_schedule, boltzmann_probabilities, boltzmann_select, VisitCounts
from cr_learner.rbf import feature_vector, q_values, RBFLayout, state_block
from cr_learner.sarsa import params_record
import numpy as np
import pytest

LAYOUT = RBFLayout(LearnerConfig().rbf_centres, LearnerConfig().rbf_sigmas)


def test_eq2_at_the_centre_by_hand():
    # sigma = 0.25: 1/(2 sigma^2) = 8; from (0.5, 0.5) the centre is at d^2 = 0, the 4 edge
    # centres at d^2 = 0.25 (exp(-2)), the 4 corners at d^2 = 0.5 (exp(-4)).
    total = 1 + 4 * math.exp(-2) + 4 * math.exp(-4)
    phi = LAYOUT.features(0.5, 0.5)
    expected = [math.exp(-4), math.exp(-2), math.exp(-4), math.exp(-2), 1.0, math.exp(-2),
                math.exp(-4), math.exp(-2), math.exp(-4)]          # angle-major grid
    np.testing.assert_allclose(phi, np.array(expected) / total, rtol=1e-15)
    assert phi[4] == pytest.approx(0.619347, abs=1e-6)


def test_eq2_at_a_corner_by_hand():
    phi = LAYOUT.features(0.0, 0.0)
    g = [1.0, math.exp(-2), math.exp(-8), math.exp(-2), math.exp(-4), math.exp(-10),
         math.exp(-8), math.exp(-10), math.exp(-16)]
    np.testing.assert_allclose(phi, np.array(g) / sum(g), rtol=1e-14)


@pytest.mark.parametrize('angle,size', [(0, 0), (1, 1), (0.3, 0.71), (0.999, 0.001)])
def test_normalized_features_sum_to_one_and_full_vector_layout(angle, size):
    assert LAYOUT.features(angle, size).sum() == pytest.approx(1.0, abs=1e-15)
    face = feature_vector(LAYOUT, Feature.FACE, angle, size)
    led = feature_vector(LAYOUT, Feature.LED, angle, size)
    assert face.shape == led.shape == (18,)
    assert state_block(Feature.FACE) == 0 and state_block(Feature.LED) == 1
    assert np.all(face[9:] == 0) and np.all(led[:9] == 0)
    assert face[:9].sum() == pytest.approx(1.0) and np.array_equal(face[:9], led[9:])
    with pytest.raises(ValueError):
        state_block(Feature.NONE)


def test_narrow_rbfs_do_not_underflow_to_nan():
    layout = RBFLayout(((0.0, 0.0), (1.0, 1.0)), (0.001, 0.001))
    phi = layout.features(0.4, 0.4)      # both Gaussians underflow unshifted
    assert np.isfinite(phi).all() and phi.sum() == pytest.approx(1.0)
    assert phi[0] == 1.0 and phi[1] == 0.0


def test_eq1_linear_in_features():
    phi = np.array([0.25, 0.75, 0.0])
    theta = np.array([[9.0, 9.0], [1.0, 2.0], [3.0, -4.0], [100.0, 100.0]])
    out = q_values(phi, theta, 1, np.empty(2))    # the block's rows start at row 1
    np.testing.assert_allclose(out, [0.25 + 2.25, 0.5 - 3.0])


def test_eq6_probabilities_and_selection_by_hand():
    q = [0.0, math.log(2.0), math.log(3.0)]
    # beta = 1: P is proportional to exp(Q) = 1, 2, 3
    np.testing.assert_allclose(boltzmann_probabilities(q, 1.0), [1 / 6, 2 / 6, 3 / 6])
    # beta = 2: proportional to 1, 4, 9
    np.testing.assert_allclose(boltzmann_probabilities(q, 2.0), [1 / 14, 4 / 14, 9 / 14])
    assert [select(q, 1.0, u) for u in (0.0, 0.16, 0.17, 0.49, 0.51, 0.999)] == \
        [0, 0, 1, 1, 2, 2]
    # large beta: greedy; no overflow for large Q
    assert select([1e6, 1e6 + 1, 0.0], 100.0, 0.5) == 1
    # a zero-weight action is never chosen, even at u close to 1
    assert select([0.0, -1e9], 100.0, 1.0 - 2 ** -53) == 0
    # only the first n_actions entries are selectable
    assert boltzmann_select(np.array([0.0, 0.0, 1e9]), 2, 1.0, 0.99) == 1


def select(q, beta, u):
    return boltzmann_select(np.array(q, dtype=float), len(q), beta, u)


def test_eq7_beta_schedule_and_cap():
    assert beta_schedule(0, 0.05, 100.0) == 1.0
    assert beta_schedule(20, 0.05, 100.0) == pytest.approx(2.0)
    assert beta_schedule(1980, 0.05, 100.0) == pytest.approx(100.0)
    assert beta_schedule(10 ** 6, 0.05, 100.0) == 100.0


def test_visit_cells_per_state_type():
    v = VisitCounts(2, 5)
    assert v.visit(0, 0.5, 0.5) == 0 and v.visit(0, 0.59, 0.41) == 1   # same cell (2, 2)
    assert v.visit(1, 0.5, 0.5) == 0                                    # other state type
    assert v.visit(0, 1.0, 1.0) == 0 and v.visit(0, 0.81, 0.99) == 1   # 1.0 is in the last cell
    counts = v.array
    assert counts.shape == (2, 5, 5) and counts[0, 2, 2] == 2 and counts[1, 2, 2] == 1
    assert counts[0, 4, 4] == 2 and counts.sum() == 5


def test_options_policies_and_termination():
    p = params_record(LearnerConfig(), 0, 0, 0)
    rotate, back, forward = A.ROTATE_TO_TARGET, A.MOVE_BACK, A.MOVE_FORWARD
    assert (rotate, back, forward) == (9, 10, 11)
    assert all(can_start(o, a, s)
               for o in (rotate, back, forward) for a in (0, 0.5, 1) for s in (0, 1))
    assert option_policy(rotate, 0.2, 0.5) == A.ROTATE_LEFT
    assert option_policy(rotate, 0.8, 0.5) == A.ROTATE_RIGHT
    assert [option_terminates(rotate, a, 0.5, p) for a in (0.39, 0.4, 0.5, 0.6, 0.61)] == \
        [False, True, True, True, False]
    assert option_policy(back, 0.5, 0.1) == A.STRAIGHT_BACK
    assert [option_terminates(back, 0.5, s, p) for s in (0.3, 0.35, 0.36)] == [False, False, True]
    assert option_policy(forward, 0.5, 0.9) == A.STRAIGHT_AHEAD
    assert ([option_terminates(forward, 0.5, s, p) for s in (0.59, 0.6, 0.7)]
            == [True, False, False])
    # timeout: 5 steps end the option whatever the state
    assert [option_ends(back, k, 0.5, 0.1, p) for k in (1, 4, 5, 6)] == [False, False, True, True]
    assert option_ends(rotate, 2, 0.0, 0.0,
                       params_record(LearnerConfig(option_timeout=2), 0, 0, 0))
