"""Property tests (hypothesis): finite inputs keep weights finite; bad inputs change nothing."""
import math

from cr_common.observation import Feature, NOTHING_SEEN, VisualState
from cr_learner.agent import Agent
from cr_learner.config import LearnerConfig
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np

unit = st.floats(min_value=0.0, max_value=1.0, allow_nan=False, allow_infinity=False)
visible = st.builds(VisualState, st.sampled_from([Feature.FACE, Feature.LED]), unit, unit)
event = st.one_of(visible, st.just(NOTHING_SEEN), st.just('mated'), st.just('trial'))
configs = st.builds(LearnerConfig, use_macros=st.booleans(),
                    role=st.sampled_from(['sender', 'receiver']),
                    alpha=st.floats(min_value=0.01, max_value=0.5))


def _apply(agent, item):
    if item == 'mated':
        agent.mated()
    elif item == 'trial':
        agent.begin_trial()
    else:
        return agent.step(item)


@settings(max_examples=60, deadline=None)
@given(configs, st.integers(0, 2 ** 32), st.lists(event, max_size=300))
def test_finite_inputs_keep_every_weight_finite(config, seed, events):
    agent = Agent(config, seed=seed)
    for item in events:
        d = _apply(agent, item)
        if d is not None:
            assert 0 <= d.action < 9 and d.option in (-1, 9, 10, 11)
            assert len(d.q_values) == config.n_actions
            assert d.learning != d.searching
    assert np.isfinite(agent.theta).all() and np.isfinite(agent.traces).all()


bad_number = st.one_of(st.just(math.nan), st.just(math.inf), st.just(-math.inf),
                       st.floats(min_value=1.0, exclude_min=True, allow_nan=False),
                       st.floats(max_value=0.0, exclude_max=True, allow_nan=False))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32), st.lists(event, max_size=50),
       st.sampled_from([Feature.FACE, Feature.LED]), bad_number, unit, st.booleans())
def test_bad_inputs_are_refused_and_change_nothing(seed, events, feature, bad, good, bad_angle):
    agent = Agent(LearnerConfig(), seed=seed)
    for item in events:
        _apply(agent, item)
    before = agent.get_state()
    state = VisualState(feature, bad, good) if bad_angle else VisualState(feature, good, bad)
    try:
        agent.step(state)
    except ValueError:
        pass
    else:
        raise AssertionError(f'{state} was accepted')
    after = agent.get_state()
    for key in ('theta', 'traces', 'visits'):
        assert before.pop(key).tobytes() == after.pop(key).tobytes()
    assert before == after
