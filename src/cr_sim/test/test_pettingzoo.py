"""The PettingZoo ParallelEnv of the mating task."""
import math

from cr_common.observation import Feature, NOTHING_SEEN, VisualState
from cr_sim.pettingzoo_env import encode, MatingEnv, parallel_env
from cr_sim.trial import TaskConfig
import numpy as np
from pettingzoo.test import parallel_api_test, parallel_seed_test
import pytest

FACING = ((1.0, 1.25, 0.0), (1.5, 1.25, math.pi))


def test_parallel_api():
    parallel_api_test(MatingEnv(TaskConfig(max_steps_per_trial=200), seed=3), num_cycles=300)


def test_parallel_seed_test():
    """The seed test of PettingZoo itself: the same seed gives the same episodes (no NaN in
    infos).
    """
    parallel_seed_test(lambda: MatingEnv(TaskConfig(max_steps_per_trial=200)), num_cycles=300)


def test_api_with_short_trials_truncates():
    env = parallel_env(config=TaskConfig(max_steps_per_trial=5), seed=0)
    parallel_api_test(env, num_cycles=20)
    obs, _ = env.reset(seed=1)
    for _ in range(5):
        obs, rew, term, trunc, info = env.step({'sender': 3, 'receiver': 3})
    assert all(trunc.values()) and not any(term.values()) and env.agents == []
    with pytest.raises(RuntimeError):
        env.step({'sender': 0, 'receiver': 0})


def test_observation_encoding():
    o = encode(VisualState(Feature.FACE, 0.4, 0.7))
    np.testing.assert_allclose(o, [0, 0, 1, 0.4, 0.7], rtol=1e-6)
    assert o.dtype == np.float32
    np.testing.assert_array_equal(encode(NOTHING_SEEN), [1, 0, 0, 0, 0])


def test_mating_rewards_both_and_ends_the_episode():
    env = MatingEnv(seed=0)
    obs, infos = env.reset(seed=0, options={'poses': FACING})
    assert obs['sender'][2] == 1.0 and env.observation_space('sender').contains(obs['sender'])
    obs, rew, term, trunc, info = env.step({'sender': 0, 'receiver': 0})
    assert rew == {'sender': 1.0, 'receiver': 1.0}
    assert term == {'sender': True, 'receiver': True} and not any(trunc.values())
    assert info['sender']['attempt'] and env.agents == []


def test_loss_of_vision_costs_minus_one():
    env = MatingEnv(seed=0)
    env.reset(seed=0, options={'poses': FACING})
    # the sender turns left in place: once the receiver leaves its field of view (+-90 deg)
    # it sees nothing, which costs it -1 exactly once; the receiver still sees the sender.
    total = 0.0
    for _ in range(60):
        obs, rew, term, trunc, info = env.step({'sender': 1, 'receiver': 0})
        total += rew['sender']
        if obs['sender'][0] == 1.0:
            break
    assert obs['sender'][0] == 1.0 and rew['sender'] == -1.0 and total == -1.0
    assert rew['receiver'] == 0.0


def test_same_seed_same_episode():
    def run():
        env = MatingEnv(TaskConfig(max_steps_per_trial=50))
        obs, _ = env.reset(seed=4)
        rng = np.random.default_rng(0)
        out = [obs['sender'].tolist()]
        while env.agents:
            obs, rew, *_ = env.step({a: int(rng.integers(9)) for a in env.agents})
            out.append((obs['sender'].tolist(), rew['sender']))
        return out
    assert run() == run()


def test_bad_action_and_render():
    env = MatingEnv(seed=0, render_mode='rgb_array')
    env.reset()
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3
    assert env.state().shape == (6,)
    with pytest.raises(ValueError):
        env.step({'sender': 9, 'receiver': 0})
    with pytest.raises(ValueError):
        MatingEnv(render_mode='human')
