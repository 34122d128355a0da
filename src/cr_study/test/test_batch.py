"""The batch engine: determinism, independence of workers, chunks and order; its run folder."""
import json

from cr_sim.config import load
from cr_study.batch import BatchSettings, chunks, run_batch, run_chunk, run_experiments
from cr_study.results import read_trials, TRIAL_COLUMNS
import numpy as np
import pytest

SMALL = {'runs': 3, 'trials': 4, 'config': load(sets=['trial.max_steps=1500'])}


@pytest.fixture(scope='module')
def serial():
    return run_experiments(BatchSettings(workers=1, chunk=1, **SMALL), progress=False)


def test_same_seed_same_records(serial):
    again = run_experiments(BatchSettings(workers=1, chunk=1, **SMALL), progress=False)
    for c in serial:
        assert again[c].tobytes() == serial[c].tobytes()


@pytest.mark.parametrize('workers,chunk', [(2, 1), (2, 2), (1, 0), (2, 0)])
def test_records_do_not_depend_on_workers_chunks_or_order(serial, workers, chunk):
    pooled = run_experiments(BatchSettings(workers=workers, chunk=chunk, **SMALL),
                             progress=False)
    reordered = run_experiments(BatchSettings(workers=workers, chunk=chunk,
                                              conditions=('no_macros', 'macros'), **SMALL),
                                progress=False)
    for c in serial:
        assert pooled[c].tobytes() == serial[c].tobytes()
        assert reordered[c].tobytes() == serial[c].tobytes()


def test_an_experiment_depends_only_on_seed_and_index(serial):
    _, _, alone, _ = run_chunk('macros', [2], BatchSettings(**SMALL))
    assert alone[0].tobytes() == serial['macros'][2].tobytes()
    _, _, other, _ = run_chunk('macros', [2], BatchSettings(base_seed=1, **SMALL))
    assert other[0].tobytes() != serial['macros'][2].tobytes()


def test_conditions_differ(serial):
    assert serial['macros'].tobytes() != serial['no_macros'].tobytes()


def test_chunks_cover_every_experiment_once_and_interleave_conditions():
    tasks = chunks(BatchSettings(runs=25, chunk=10))
    assert [(c, e[0], len(e)) for c, e in tasks] == [
        ('macros', 0, 10), ('no_macros', 0, 10), ('macros', 10, 10), ('no_macros', 10, 10),
        ('macros', 20, 5), ('no_macros', 20, 5)]
    assert [len(e) for _, e in chunks(BatchSettings(runs=25, chunk=0, workers=2))] == \
        [13, 13, 12, 12]


def test_run_batch_writes_the_run_folder(tmp_path):
    res = run_batch(BatchSettings(runs=2, trials=3, workers=1, config=SMALL['config']),
                    out_dir=str(tmp_path), progress=False, n_boot=50)
    for name in ('trials.csv', 'summary.json', 'fig3_reward.png', 'fig4_states.png',
                 'actions_per_mating.png'):
        assert (tmp_path / name).stat().st_size > 0, name
    back = read_trials(str(tmp_path / 'trials.csv'))
    assert set(back) == {'macros', 'no_macros'}
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['run']['kind'] == 'batch' and summary['run']['experiments'] == [0, 1]
    assert summary['claims'] and all('verdict' in c for c in summary['claims'])
    with open(tmp_path / 'trials.csv') as f:
        assert f.readline().strip().split(',') == TRIAL_COLUMNS
    total = 0
    for c, (seed, experiments, records) in back.items():
        assert (seed, experiments) == (0, [0, 1])
        mine = res.records[c]
        total += int(mine['steps'].sum())
        for field in ('steps', 'mated', 'truncated', 'losses', 'learning_steps', 'face',
                      'attempts', 'search_steps'):
            np.testing.assert_array_equal(records[field], mine[field], err_msg=field)
        for field in ('reward', 'learning_time', 'cumulative_learning_time'):
            np.testing.assert_allclose(records[field], mine[field], atol=1e-6, err_msg=field)
        assert summary['conditions'][c]['truncated_trials'] == int(mine['truncated'].sum())
    assert summary['performance']['control_steps'] == total


def test_truncated_trials_are_counted_not_hidden():
    res = run_batch(BatchSettings(runs=1, trials=2, workers=1, conditions=('no_macros',),
                                  config=load(sets=['trial.max_steps=10'])),
                    progress=False, n_boot=20)
    d = res.data['no_macros']
    assert d.truncated.shape == (1, 2)
    assert res.summary['conditions']['no_macros']['truncated_trials'] == int(d.truncated.sum())
    assert d.truncated.sum() >= 1                # 10 steps are rarely enough to mate
    assert (res.records['no_macros']['steps'] <= 10).all()


def test_bad_settings():
    for kw in ({'runs': 0}, {'trials': 0}, {'workers': -1}, {'conditions': ('x',)},
               {'vision': 'x'}, {'base_seed': -1}, {'conditions': ()}, {'chunk': -1},
               {'config': {'learner.alpha': 7.0}}):
        with pytest.raises(ValueError):
            BatchSettings(**kw)


def test_rendered_and_analytic_vision_give_the_same_records():
    """One camera geometry: the rendered image and OpenCV find exactly the analytic blobs."""
    s = {'runs': 1, 'trials': 3, 'workers': 1, 'conditions': ('macros',),
         'config': load(sets=['trial.max_steps=800'])}
    analytic = run_experiments(BatchSettings(**s), progress=False)['macros']
    rendered = run_experiments(BatchSettings(vision='rendered', **s), progress=False)['macros']
    assert analytic.tobytes() == rendered.tobytes()
