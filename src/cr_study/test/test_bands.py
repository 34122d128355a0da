"""compare --bands: a run of the same configuration agrees with the batch's 95 % bands; a run
of another configuration does not; the files and exit codes."""
import json

import pytest

from cr_sim.config import load
from cr_study.batch import BatchSettings, run_batch
from cr_study.compare import BAND_STATISTICS, main

CONFIG = load(sets=['trial.max_steps=600'])


def batch_run(tmp, name, runs, seed, config=CONFIG, conditions=('macros',)):
    out = tmp / name
    run_batch(BatchSettings(runs=runs, trials=30, base_seed=seed, conditions=conditions,
                            workers=1, config=config), str(out), progress=False, plots=False,
              n_boot=20)
    return str(out)


@pytest.fixture(scope='module')
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('bands')
    return {'batch': batch_run(tmp, 'batch', 40, 0),
            'same': [batch_run(tmp, f'same{k}', 1, 100 + k) for k in range(3)],
            # vision lost in 30 % of the frames: another world, far lower rewards
            'other': [batch_run(tmp, f'other{k}', 1, 200 + k,
                                load(sets=['trial.max_steps=600', 'camera.loss_probability=0.3']))
                      for k in range(3)],
            'tmp': tmp}


def test_runs_of_the_same_configuration_agree(runs, capsys):
    out = runs['tmp'] / 'cmp_same'
    assert main(['--bands', runs['batch'], *runs['same'], '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'every statistic agrees' in text
    summary = json.loads((out / 'bands.json').read_text())
    assert summary['agree'] is True
    assert set(summary['statistics']) == {f'macros/{n}' for n, _, _ in BAND_STATISTICS} | {
        'macros/reward_ma5_per_trial'}
    assert (out / 'bands.csv').read_text().count('\n') == 3 * (len(BAND_STATISTICS) + 1) + 1
    assert (out / 'bands_macros.png').stat().st_size > 0


def test_runs_of_another_configuration_do_not(runs, capsys):
    assert main(['--bands', runs['batch'], *runs['other']]) == 1
    assert 'fall outside' in capsys.readouterr().out


def test_a_run_longer_than_the_batch_or_missing_is_refused(runs, tmp_path, capsys):
    assert main(['--bands', runs['batch'], str(tmp_path)]) == 2
    assert 'no trials.csv' in capsys.readouterr().err
    longer = batch_run(tmp_path, 'longer', 1, 9)
    short = tmp_path / 'short'
    run_batch(BatchSettings(runs=5, trials=10, conditions=('macros',), workers=1,
                            config=CONFIG), str(short), progress=False, plots=False, n_boot=20)
    assert main(['--bands', str(short), longer]) == 2
    assert 'the batch only 10' in capsys.readouterr().err
