"""The agent: eqs (3)-(5), (8), task semantics, against hand-computed numbers."""
import math

from cr_common.observation import Feature, NOTHING_SEEN, VisualState
from cr_learner import actions as A
from cr_learner.agent import Agent, Decision
from cr_learner.config import LearnerConfig
import numpy as np
import pytest

FACE, LED = Feature.FACE, Feature.LED
ALPHA, GAMMA, LAM = 0.125, 0.95, 0.4
GRID = [(a, s) for a in (0.0, 0.5, 1.0) for s in (0.0, 0.5, 1.0)]


def phi(angle, size):
    """Eq. (2) written out: sigma = 0.25, so exp(-d^2 / (2 * 0.0625)) = exp(-8 d^2)."""
    g = np.array([math.exp(-8.0 * ((angle - ca) ** 2 + (size - cs) ** 2)) for ca, cs in GRID])
    return g / g.sum()


def see(feature, angle, size):
    return VisualState(feature, angle, size)


def test_one_sarsa_lambda_update_by_hand():
    agent = Agent(LearnerConfig(use_macros=False), seed=3)
    c = 0.1 * np.arange(9)
    agent.theta[0:9, :] = c                       # Q(face state, a) = c[a] (features sum to 1)
    theta0 = agent.theta.copy()
    d1 = agent.step(see(FACE, 0.3, 0.7))
    a1 = d1.action
    assert math.isnan(d1.td_error) and d1.learning and not d1.searching and d1.option == -1
    np.testing.assert_allclose(d1.q_values, c, rtol=1e-14)
    e1 = np.zeros((18, 9))
    e1[0:9, a1] = phi(0.3, 0.7)                   # eq (5) from zero traces
    np.testing.assert_allclose(agent.traces, e1, rtol=1e-14)
    np.testing.assert_array_equal(agent.theta, theta0)

    d2 = agent.step(see(FACE, 0.6, 0.2))
    a2 = d2.action
    delta = 0.0 + GAMMA * c[a2] - c[a1]           # eq (4)
    assert d2.td_error == pytest.approx(delta, abs=1e-14)
    np.testing.assert_allclose(d2.q_values, c, rtol=1e-14)   # Q_t: before this step's update
    np.testing.assert_allclose(agent.theta, theta0 + ALPHA * delta * e1, atol=1e-15)   # eq (3)
    e2 = GAMMA * LAM * e1
    e2[0:9, a2] += phi(0.6, 0.2)                  # eq (5)
    np.testing.assert_allclose(agent.traces, e2, atol=1e-15)


def test_trace_decay_across_steps_and_state_types():
    agent = Agent(LearnerConfig(use_macros=False), seed=5)
    states = [(FACE, 0.2, 0.2), (FACE, 0.4, 0.9), (LED, 0.7, 0.5), (LED, 0.7, 0.5)]
    expected = np.zeros((18, 9))
    for feature, a, s in states:
        d = agent.step(see(feature, a, s))
        rows = slice(0, 9) if feature == FACE else slice(9, 18)
        expected *= GAMMA * LAM
        expected[rows, d.action] += phi(a, s)
    # theta stays 0 (all deltas are 0), so the traces are pure eq (5)
    assert not agent.theta.any()
    np.testing.assert_allclose(agent.traces, expected, rtol=1e-14)


def test_beta_schedule_uses_visits_of_the_cell_per_state_type():
    agent = Agent(LearnerConfig(c_beta=0.5, beta_max=2.0), seed=0)
    betas = [agent.step(see(FACE, 0.5, 0.5)).beta for _ in range(4)]
    assert betas == [1.0, 1.5, 2.0, 2.0]                   # eq (7) and its cap
    assert agent.step(see(LED, 0.5, 0.5)).beta == 1.0       # other state type: own counts
    assert agent.step(see(FACE, 0.1, 0.5)).beta == 1.0      # other cell
    counts = agent.visit_counts
    assert counts[0, 2, 2] == 4 and counts[1, 2, 2] == 1 and counts.sum() == 6


def _forced_option(option, value=50.0, **config):
    agent = Agent(LearnerConfig(**config), seed=11)
    agent.theta[:, option] = value       # Q(s, option) = 50 >> 0: chosen with P ~ 1 - 11e-50
    return agent


def test_eq8_option_ending_after_three_steps():
    agent = _forced_option(A.MOVE_BACK)
    sizes = (0.1, 0.2, 0.3)
    for k, size in enumerate(sizes):
        d = agent.step(see(FACE, 0.5, size))
        assert (d.option, d.action) == (A.MOVE_BACK, A.STRAIGHT_BACK)
        assert math.isnan(d.option_td_error)
        assert agent.option_in_progress == A.MOVE_BACK
    d = agent.step(see(FACE, 0.5, 0.4))                     # size > 0.35: terminates, T = 3
    # eq (8): R = 0 (no reward on the way), gamma^3 max_a Q_t(s_{t+3}, a) = gamma^3 * 50
    delta = 0.0 + GAMMA ** 3 * 50.0 - 50.0
    assert d.option_td_error == pytest.approx(delta, rel=1e-14)
    expected = np.full(18, 50.0)
    expected[0:9] += ALPHA * delta * phi(0.5, 0.1)          # gradient of Q(s_t, o) only
    np.testing.assert_allclose(agent.theta[:, A.MOVE_BACK], expected, rtol=1e-14)


def test_eq8_option_ended_by_vision_loss_with_known_rewards():
    agent = _forced_option(A.MOVE_BACK)
    for size in (0.1, 0.2, 0.3):
        agent.step(see(FACE, 0.5, size))
    d = agent.step(NOTHING_SEEN)                            # r_{t+1} = r_{t+2} = 0, r_{t+3} = -1
    R = 0.0 + GAMMA * 0.0 + GAMMA ** 2 * -1.0
    assert d.option_td_error == pytest.approx(R - 50.0, rel=1e-14)   # terminal: no bootstrap
    assert d.reward == -1.0 and d.td_error == -1.0          # primitive: -1 - Q(s, back) = -1 - 0
    expected = np.full(18, 50.0)
    expected[0:9] += ALPHA * (R - 50.0) * phi(0.5, 0.1)
    np.testing.assert_allclose(agent.theta[:, A.MOVE_BACK], expected, rtol=1e-14)
    # the primitive straight-back column got -alpha * e with e of eq (5) over the 3 steps
    e = (GAMMA * LAM) ** 2 * phi(0.5, 0.1) + GAMMA * LAM * phi(0.5, 0.2) + phi(0.5, 0.3)
    np.testing.assert_allclose(agent.theta[0:9, A.STRAIGHT_BACK], -ALPHA * e, rtol=1e-13)
    assert agent.option_in_progress == -1 and not agent.traces.any()


def test_option_timeout_after_five_steps():
    agent = _forced_option(A.MOVE_BACK)
    decisions = [agent.step(see(FACE, 0.5, 0.1)) for _ in range(6)]   # never terminates
    assert all(math.isnan(d.option_td_error) for d in decisions[:5])
    assert decisions[5].option_td_error == pytest.approx(50.0 * (GAMMA ** 5 - 1.0), rel=1e-14)
    agent = _forced_option(A.MOVE_BACK, option_timeout=2)
    decisions = [agent.step(see(FACE, 0.5, 0.1)) for _ in range(3)]
    assert decisions[2].option_td_error == pytest.approx(50.0 * (GAMMA ** 2 - 1.0), rel=1e-14)


def test_option_executes_at_least_one_step():
    agent = _forced_option(A.ROTATE_TO_TARGET)
    d0 = agent.step(see(FACE, 0.5, 0.5))        # already in the band [0.4, 0.6]
    assert (d0.option, d0.action) == (A.ROTATE_TO_TARGET, A.ROTATE_RIGHT)
    d1 = agent.step(see(FACE, 0.45, 0.5))
    assert d1.option_td_error == pytest.approx(GAMMA * 50.0 - 50.0, rel=1e-14)    # T = 1
    agent = _forced_option(A.ROTATE_TO_TARGET)
    assert agent.step(see(LED, 0.1, 0.5)).action == A.ROTATE_LEFT
    assert agent.step(see(LED, 0.3, 0.5)).action == A.ROTATE_LEFT    # still outside the band
    agent = _forced_option(A.MOVE_FORWARD)
    assert agent.step(see(FACE, 0.5, 0.9)).action == A.STRAIGHT_AHEAD
    assert math.isfinite(agent.step(see(FACE, 0.5, 0.55)).option_td_error)   # size < 0.6


def test_primitive_sarsa_bootstraps_on_the_executed_primitive_inside_an_option():
    agent = _forced_option(A.MOVE_BACK)
    agent.theta[0:9, A.STRAIGHT_BACK] = 0.2
    agent.step(see(FACE, 0.5, 0.1))
    d = agent.step(see(FACE, 0.5, 0.2))
    # delta = gamma Q(s', straight back) - Q(s, straight back), not the option's value 50
    assert d.td_error == pytest.approx(GAMMA * 0.2 - 0.2, rel=1e-13)


@pytest.mark.parametrize('feature,angle,attempt', [
    (FACE, 0.5, True), (FACE, 0.25, True), (FACE, 0.75, True), (FACE, 0.24, False),
    (FACE, 0.76, False), (LED, 0.5, False), (LED, 0.3, False)])
def test_sending_needs_the_face_within_pi_over_4(feature, angle, attempt):
    sender = _forced_option(A.STOP_OR_SEND, use_macros=False)
    d = sender.step(see(feature, angle, 0.5))
    assert d.action == A.STOP_OR_SEND and d.attempt is attempt
    receiver = _forced_option(A.STOP_OR_SEND, role='receiver')
    d = receiver.step(see(feature, angle, 0.5))
    assert d.action == A.STOP_OR_SEND and d.attempt is False


def test_vision_loss_gives_minus_one_and_searches_without_learning():
    agent = Agent(LearnerConfig(use_macros=False), seed=2)
    c = 0.1 * np.arange(9)
    agent.theta[0:9, :] = c
    d1 = agent.step(see(FACE, 0.3, 0.3))
    theta1 = agent.theta.copy()
    d2 = agent.step(NOTHING_SEEN)
    delta = -1.0 - c[d1.action]                               # terminal update
    assert d2.reward == -1.0 and d2.td_error == pytest.approx(delta, rel=1e-14)
    assert d2.searching and not d2.learning and d2.option == -1 and not d2.attempt
    assert d2.action in (A.ROTATE_LEFT, A.ROTATE_RIGHT)
    assert math.isnan(d2.beta) and len(d2.q_values) == 9 and all(map(math.isnan, d2.q_values))
    expected = theta1.copy()
    expected[0:9, d1.action] += ALPHA * delta * phi(0.3, 0.3)
    np.testing.assert_allclose(agent.theta, expected, rtol=1e-14)
    assert not agent.traces.any() and agent.searching
    theta2 = agent.theta.copy()
    for _ in range(3):                                        # blind: same turn, nothing learned
        d = agent.step(NOTHING_SEEN)
        assert d.action == d2.action and d.reward == 0.0 and math.isnan(d.td_error)
    np.testing.assert_array_equal(agent.theta, theta2)
    d = agent.step(see(LED, 0.5, 0.5))                        # seen again: starts afresh
    assert d.learning and not d.searching and math.isnan(d.td_error)


def test_search_direction_is_random_per_search_and_start_blind_is_not_punished():
    directions = set()
    for seed in range(20):
        agent = Agent(LearnerConfig(), seed=seed)
        d = agent.step(NOTHING_SEEN)                          # trial starts blind
        assert d.reward == 0.0 and math.isnan(d.td_error) and d.searching
        directions.add(d.action)
    assert directions == {A.ROTATE_LEFT, A.ROTATE_RIGHT}


def test_mating_gives_plus_one_terminal_update():
    agent = _forced_option(A.STOP_OR_SEND, value=0.5, use_macros=False)
    agent.theta[:, 1:] = -50.0
    d = agent.step(see(FACE, 0.5, 0.5))
    assert d.attempt
    theta = agent.theta.copy()
    agent.mated()
    expected = theta.copy()
    expected[0:9, 0] += ALPHA * (1.0 - 0.5) * phi(0.5, 0.5)     # delta = 1 - Q(s, a)
    np.testing.assert_allclose(agent.theta, expected, rtol=1e-14)
    assert not agent.traces.any()
    agent.begin_trial()
    assert math.isnan(agent.step(see(FACE, 0.5, 0.5)).td_error)


def test_mating_during_an_option_ends_it_with_discounted_plus_one():
    agent = _forced_option(A.MOVE_BACK, role='receiver')
    agent.step(see(FACE, 0.5, 0.1))
    agent.step(see(FACE, 0.5, 0.2))                    # T = 2 primitives when mated
    agent.mated()
    expected = np.full(18, 50.0)
    expected[0:9] += ALPHA * (GAMMA * 1.0 - 50.0) * phi(0.5, 0.1)
    np.testing.assert_allclose(agent.theta[:, A.MOVE_BACK], expected, rtol=1e-14)
    assert agent.option_in_progress == -1


def test_without_macros_only_primitives_are_selectable():
    agent = Agent(LearnerConfig(use_macros=False), seed=1)
    assert agent.theta.shape == (18, 9)
    rng = np.random.default_rng(0)
    for _ in range(300):
        d = agent.step(see(FACE, float(rng.random()), float(rng.random())))
        assert 0 <= d.action < 9 and d.option == -1 and len(d.q_values) == 9
    assert Agent(LearnerConfig(), seed=1).theta.shape == (18, 12)


def test_begin_trial_keeps_weights_and_visits():
    agent = Agent(LearnerConfig(), seed=4)
    agent.theta[:] = 0.3
    for a in (0.1, 0.2, 0.3):
        agent.step(see(FACE, a, 0.5))
    theta, counts = agent.theta.copy(), agent.visit_counts
    agent.begin_trial()
    np.testing.assert_array_equal(agent.theta, theta)
    np.testing.assert_array_equal(agent.visit_counts, counts)
    assert not agent.traces.any() and agent.option_in_progress == -1 and agent.n_trials == 1
    assert math.isnan(agent.step(see(FACE, 0.5, 0.5)).td_error)


@pytest.mark.parametrize('state', [
    VisualState(FACE, math.nan, 0.5), VisualState(FACE, 0.5, math.inf),
    VisualState(LED, -math.inf, 0.5), VisualState(LED, 1.01, 0.5), VisualState(FACE, 0.5, -0.01),
    VisualState(FACE, None, 0.5), VisualState(7, 0.5, 0.5)])
def test_bad_input_is_refused_before_any_change(state):
    agent = Agent(LearnerConfig(), seed=9)
    for a in (0.2, 0.5, 0.8):
        agent.step(see(FACE, a, 0.4))
    before = agent.get_state()
    with pytest.raises(ValueError):
        agent.step(state)
    after = agent.get_state()
    for key in ('theta', 'traces', 'visits'):
        np.testing.assert_array_equal(before.pop(key), after.pop(key))
    assert before == after


def _stream(seed, n):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.05:
            out.append(NOTHING_SEEN)
        elif r < 0.07:
            out.append('mated')
        else:
            out.append(see(FACE if r < 0.6 else LED, float(rng.random()), float(rng.random())))
    return out


def _run(agent, stream):
    log = []
    for item in stream:
        if item == 'mated':
            agent.mated()
            agent.begin_trial()
        else:
            log.append(repr(agent.step(item)))
    return log


@pytest.mark.parametrize('use_macros', [True, False])
def test_same_seed_same_observations_bit_identical(use_macros):
    stream = _stream(0, 2000)
    a = Agent(LearnerConfig(use_macros=use_macros), seed=42, experiment=1)
    b = Agent(LearnerConfig(use_macros=use_macros), seed=42, experiment=1)
    assert _run(a, stream) == _run(b, stream)
    assert a.theta.tobytes() == b.theta.tobytes() and a.traces.tobytes() == b.traces.tobytes()
    c = Agent(LearnerConfig(use_macros=use_macros), seed=43, experiment=1)
    assert _run(c, stream) != _run(Agent(LearnerConfig(use_macros=use_macros), 42, 1), stream)


def test_decision_is_plain_frozen_data():
    d = Agent(LearnerConfig(), seed=0).step(see(FACE, 0.5, 0.5))
    assert isinstance(d, Decision)
    assert type(d.action) is int and type(d.option) is int and type(d.beta) is float
    assert type(d.td_error) is float and all(type(q) is float for q in d.q_values)
    assert len(d.q_values) == 12
    with pytest.raises(AttributeError):
        d.action = 3
    assert d == Decision(*[getattr(d, f) for f in Decision.__dataclass_fields__])


def test_fast_decision_equals_the_constructor():
    from cr_learner.agent import _decision
    values = (3, 10, False, True, False, 2.5, (0.1, 0.2), 0.3, -1.0, 0.4)
    assert _decision(*values) == Decision(*values)
    assert repr(_decision(*values)) == repr(Decision(*values))
    assert hash(_decision(*values)) == hash(Decision(*values))
