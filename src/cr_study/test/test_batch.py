"""The batch engine: determinism, independence of workers and order, outputs."""
import json

import numpy as np
import pytest

from cr_study.batch import (CSV_FIELDS, BatchSettings, condition_data_from_rows,
                          read_csv, run_batch, run_experiment, run_experiments)

SMALL = dict(runs=2, trials=4, max_steps_per_trial=1500)


def _rows(results):
    return [row for r in results for row in r.rows()]


@pytest.fixture(scope='module')
def serial():
    return run_experiments(BatchSettings(workers=1, **SMALL), progress=False)


def test_same_seed_same_rows(serial):
    again = run_experiments(BatchSettings(workers=1, **SMALL), progress=False)
    assert _rows(again) == _rows(serial)


def test_results_do_not_depend_on_workers_or_order(serial):
    pooled = run_experiments(BatchSettings(workers=2, **SMALL), progress=False)
    assert _rows(pooled) == _rows(serial)
    reordered = run_experiments(
        BatchSettings(workers=2, conditions=('no_macros', 'macros'), **SMALL), progress=False)
    key = lambda r: (r['condition'], r['experiment'], r['trial'])  # noqa: E731
    assert sorted(_rows(reordered), key=key) == sorted(_rows(serial), key=key)


def test_an_experiment_depends_only_on_its_seed(serial):
    # experiment 1 of base seed 0 is experiment 0 of base seed 1
    alone = run_experiment('macros', 0, BatchSettings(runs=1, trials=4, base_seed=1,
                                                      max_steps_per_trial=1500))
    mine = [r for r in serial if r.condition == 'macros' and r.experiment == 1][0]
    assert alone.seed == mine.seed == 1
    assert alone.rows()[0]['trial'] == 0
    strip = lambda rows: [{k: v for k, v in r.items() if k != 'experiment'} for r in rows]  # noqa
    assert strip(alone.rows()) == strip(mine.rows())


def test_conditions_differ(serial):
    a = [r for r in serial if r.condition == 'macros'][0].rows()
    b = [r for r in serial if r.condition == 'no_macros'][0].rows()
    assert a != b


def test_run_batch_writes_everything(tmp_path):
    res = run_batch(BatchSettings(runs=2, trials=3, workers=1, max_steps_per_trial=1500),
                    out_dir=str(tmp_path), progress=False, n_boot=50)
    for name in ('trials.csv', 'summary.json', 'fig3_reward.png', 'fig4_states.png',
                 'actions_per_mating.png'):
        assert (tmp_path / name).stat().st_size > 0, name
    rows = read_csv(str(tmp_path / 'trials.csv'))
    assert len(rows) == 2 * 2 * 3
    assert list(rows[0].keys()) == CSV_FIELDS
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['seeds'] == [0, 1]
    assert set(summary['conditions']) == {'macros', 'no_macros'}
    assert summary['claims'] and all('verdict' in c for c in summary['claims'])
    assert summary['performance']['control_steps'] == sum(int(r['steps']) for r in rows)
    for c in ('macros', 'no_macros'):
        s = summary['conditions'][c]
        assert s['truncated_trials'] == sum(int(r['truncated']) for r in rows
                                            if r['condition'] == c)
        # the CSV read back gives the same arrays
        a, b = res.data[c], condition_data_from_rows(rows, c)
        for f in ('reward', 'reward_r', 'actions', 'cum_learning_time', 'mated', 'truncated',
                  'face'):
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), err_msg=f)


def test_truncated_trials_are_counted_not_hidden():
    res = run_batch(BatchSettings(runs=1, trials=2, workers=1, max_steps_per_trial=5,
                                  conditions=('no_macros',)), progress=False, n_boot=20)
    d = res.data['no_macros']
    assert d.truncated.shape == (1, 2)
    assert res.summary['conditions']['no_macros']['truncated_trials'] == int(d.truncated.sum())
    assert d.truncated.sum() >= 1                # 5 steps are rarely enough to mate
    assert all(r.steps <= 5 for r in res.results[0].records)


def test_bad_settings():
    for kw in (dict(runs=0), dict(trials=0), dict(workers=-1), dict(conditions=('x',)),
               dict(vision='x'), dict(base_seed=-1), dict(conditions=())):
        with pytest.raises(ValueError):
            BatchSettings(**kw)


def test_rendered_and_analytic_vision_agree():
    """Tolerance (camera engineer's test_camera_analytic.py): with the default, noise-free
    camera the two paths give the same feature and |d angle| <= 0.01, |d size| <= 0.02 for
    >= 99.5 % of poses. Over a short run both paths give identical decisions as long as no
    Boltzmann choice or option termination sits on such a rounding difference, so we require:
    the same states within the tolerance along the analytic run's trajectory (every step), and
    identical trial results for this seed (measured: identical)."""
    from cr_sim.mating_task import MatingTask, TaskConfig
    s = BatchSettings(runs=1, trials=3, workers=1, max_steps_per_trial=800,
                      conditions=('macros',))
    ana = run_experiment('macros', 0, s)
    ren = run_experiment('macros', 0, BatchSettings(**{**s.to_dict(), 'vision': 'rendered',
                                                       'conditions': ('macros',),
                                                       'learner_overrides': ()}))
    # state agreement on the same poses along a random trajectory
    from cr_sim.world import World
    ta, tr = MatingTask(0, TaskConfig()), MatingTask(0, TaskConfig(vision='rendered'))
    world = World()
    rng = np.random.default_rng(1)
    bad = 0
    n = 300
    for _ in range(n):
        ta.set_poses(world.poses)
        tr.set_poses(world.poses)
        for a, b in zip(ta.observe(), tr.observe()):
            same = a.feature == b.feature and (not a.visible or (
                abs(a.angle - b.angle) <= 0.01 and abs(a.size - b.size) <= 0.02))
            bad += not same
        world.step(rng.uniform(-0.2, 0.2, size=(2, 2)))
    assert bad <= 0.005 * 2 * n + 1
    assert ana.rows() == ren.rows()
