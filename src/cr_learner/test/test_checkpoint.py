"""Checkpoints: bit-identical continuation; corrupt or mismatched files are refused."""
import json
import math
import zipfile

import numpy as np
import pytest

from cr_learner import checkpoint
from cr_learner.agent import Agent
from cr_learner.checkpoint import CheckpointError, load, save
from cr_learner.config import LearnerConfig
from cr_common.observation import NOTHING_SEEN, Feature, VisualState


def _stream(seed, n):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.04:
            out.append(NOTHING_SEEN)
        elif r < 0.05:
            out.append('mated')
        else:
            out.append(VisualState(Feature.FACE if r < 0.6 else Feature.LED,
                                   float(rng.random()), float(rng.random())))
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


def _agent_in(condition, config=LearnerConfig(), seed=7):
    """An agent run on a stream until ``condition(agent)`` holds; returns it and the rest."""
    agent = Agent(config, seed=seed)
    stream = _stream(seed, 3000)
    for i, item in enumerate(stream):
        _run(agent, [item])
        if i > 100 and condition(agent):
            return agent, stream[i + 1:]
    raise AssertionError('condition never met')


@pytest.mark.parametrize('condition', [
    lambda a: a.option_in_progress >= 0,              # mid-option
    lambda a: a.searching,                            # mid-search
    lambda a: a.option_in_progress < 0 and not a.searching,
])
def test_round_trip_continues_bit_identically(tmp_path, condition):
    agent, rest = _agent_in(condition)
    path = tmp_path / 'learner.ckpt'
    save(agent, path)
    restored = load(path, config=agent.config)
    assert restored.option_in_progress == agent.option_in_progress
    assert restored.theta.tobytes() == agent.theta.tobytes()
    assert _run(restored, rest) == _run(agent, rest)
    assert restored.theta.tobytes() == agent.theta.tobytes()
    assert restored.traces.tobytes() == agent.traces.tobytes()
    assert restored.n_steps == agent.n_steps and restored.n_trials == agent.n_trials


def test_interrupted_run_equals_uninterrupted_run(tmp_path):
    stream = _stream(1, 2000)
    whole = Agent(LearnerConfig(), seed=3)
    log_whole = _run(whole, stream)
    first = Agent(LearnerConfig(), seed=3)
    log = _run(first, stream[:777])
    save(first, tmp_path / 'a.npz')
    second = load(tmp_path / 'a.npz')
    log += _run(second, stream[777:])
    assert log == log_whole
    assert second.theta.tobytes() == whole.theta.tobytes()
    assert second.visit_counts.tobytes() == whole.visit_counts.tobytes()
    # the counters of its draws too: the continuation draws what the whole run drew
    assert second.get_state()['record'] == whole.get_state()['record']


def test_save_is_atomic_and_leaves_no_temporary_files(tmp_path):
    agent, _ = _agent_in(lambda a: a.option_in_progress >= 0)
    path = tmp_path / 'x.ckpt'
    save(agent, path)
    save(agent, path)                                     # overwrite in place
    assert sorted(p.name for p in tmp_path.iterdir()) == ['x.ckpt']
    with zipfile.ZipFile(path) as z:                      # plain npz members, no pickle
        assert sorted(z.namelist()) == ['meta.npy', 'theta.npy', 'traces.npy', 'visits.npy']
    np.load(path, allow_pickle=False)['meta']


@pytest.fixture
def saved(tmp_path):
    agent, _ = _agent_in(lambda a: a.option_in_progress >= 0)
    path = tmp_path / 'good.ckpt'
    save(agent, path)
    return agent, path


def test_garbage_empty_and_truncated_files_are_refused(saved, tmp_path):
    _, path = saved
    data = path.read_bytes()
    cases = {'garbage': b'this is not a checkpoint' * 10, 'empty': b'',
             'truncated': data[: len(data) // 2], 'tail': data[len(data) // 2:]}
    for name, content in cases.items():
        bad = tmp_path / name
        bad.write_bytes(content)
        with pytest.raises(CheckpointError):
            load(bad)


def test_flipped_bytes_are_refused(saved, tmp_path):
    _, path = saved
    data = bytearray(path.read_bytes())
    for offset in range(40, len(data) - 40, max(1, len(data) // 25)):
        corrupt = bytearray(data)
        corrupt[offset] ^= 0xFF
        bad = tmp_path / 'flipped.ckpt'
        bad.write_bytes(bytes(corrupt))
        try:
            agent = load(bad)
        except CheckpointError:
            continue
        # A flip the zip layer tolerates (e.g. in an unused header field) must not change
        # what is loaded.
        assert agent.theta.tobytes() == saved[0].theta.tobytes()


def _rewrite(path, out, meta_edit=None, **arrays):
    with np.load(path, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    meta = json.loads(str(members['meta']))
    if meta_edit:
        meta_edit(meta)
    members.update(arrays)
    members['meta'] = np.array(json.dumps(meta))
    with open(out, 'wb') as f:
        np.savez(f, **members)


def test_other_version_format_config_or_shape_are_refused(saved, tmp_path):
    agent, path = saved
    bad = tmp_path / 'bad.ckpt'
    _rewrite(path, bad, lambda m: m.update(version=1))
    with pytest.raises(CheckpointError, match='version'):
        load(bad)
    _rewrite(path, bad, lambda m: m.update(format='something.else'))
    with pytest.raises(CheckpointError):
        load(bad)
    with pytest.raises(CheckpointError, match='config'):
        load(path, config=LearnerConfig(alpha=0.2))
    _rewrite(path, bad, lambda m: m['config'].update(alpha=7.0))
    with pytest.raises(CheckpointError, match='alpha'):
        load(bad)
    _rewrite(path, bad, lambda m: m['config'].update(use_macros=False))   # 12 columns saved
    with pytest.raises(CheckpointError):
        load(bad)
    # a consistent digest but the wrong shape
    theta = np.zeros((18, 9))
    def fix_digest(m):
        arrays = {'theta': theta, 'traces': np.zeros((18, 9)),
                  'visits': np.zeros((2, 5, 5), dtype=np.int64)}
        m['digest'] = checkpoint._digest(arrays)
    _rewrite(path, bad, fix_digest, theta=theta, traces=np.zeros((18, 9)),
             visits=np.zeros((2, 5, 5), dtype=np.int64))
    with pytest.raises(CheckpointError, match='theta'):
        load(bad)
    _rewrite(path, bad, lambda m: m['state']['record'].pop('n_choices'))
    with pytest.raises(CheckpointError):
        load(bad)
    _rewrite(path, bad, lambda m: m['state']['record'].update(option=4))
    with pytest.raises(CheckpointError, match='option'):
        load(bad)
    _rewrite(path, bad, theta=np.full((18, 12), math.nan))
    with pytest.raises(CheckpointError, match='digest'):
        load(bad)


def test_pickled_members_are_refused(saved, tmp_path):
    _, path = saved
    bad = tmp_path / 'pickle.ckpt'
    with np.load(path, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    members['meta'] = np.array([{'evil': 1}], dtype=object)
    with open(bad, 'wb') as f:
        np.savez(f, **members)
    with pytest.raises(CheckpointError):
        load(bad)


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        load(tmp_path / 'nope.ckpt')


def test_extra_is_kept_and_the_state_at_a_trial_start_is_restored(tmp_path):
    """What the learner node keeps with a checkpoint (the last books), and going back to the
    state at a trial's start (a trial placed again) continues as the first time did."""
    agent, rest = _agent_in(lambda a: a.n_trials >= 2)
    path = tmp_path / 'learner.ckpt'
    books = {'trial': 4, 'next_trial': 5, 'reward': 1.0, 'face': [0] * 25}
    save(agent, path, extra={'books': books})
    assert checkpoint.load_extra(path) == {'books': books}
    save(agent, path)
    assert checkpoint.load_extra(path) == {}
    start = agent.get_state()
    first = _run(agent, rest[:200])
    agent.set_state(start)
    assert _run(agent, rest[:200]) == first
