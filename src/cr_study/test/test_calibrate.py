"""The calibration of the hardware profile: the objective's terms, the statistics it reads,
the held-out guard, and a search, a selection and a sensitivity study on a tiny budget.
"""
import csv
import json
import math

from cr_sim.config import load, PROFILES
from cr_study import calibrate
from cr_study.calibrate import (loss_terms, MISSING, PARAMETERS, run_macros, statistics,
                                TARGETS, term)
from cr_study.claims import first_crossing, moving_mean
import numpy as np
import pytest

PAPER = {'reward': 0.6, 'actions': 10.0, 'time_100': 1000.0, 'learned': 100.0, 'early': 0.0}


def test_the_paper_s_figures_cost_nothing_and_one_tolerance_costs_one():
    assert loss_terms(PAPER)['loss'] == 0.0
    by = {t.name: t for t in TARGETS}
    assert term(by['reward'], 0.7) == pytest.approx(1.0)
    assert term(by['reward'], 0.5) == pytest.approx(1.0)
    assert term(by['actions'], 12.5) == pytest.approx(1.0)      # a factor 1.25 either way
    assert term(by['actions'], 8.0) == pytest.approx(1.0)
    assert term(by['time_100'], 2000.0) == pytest.approx((math.log(2) / math.log(1.25)) ** 2)
    assert term(by['learned'], 150.0) == pytest.approx(4.0)
    assert term(by['early'], 0.5) == 0.0 and term(by['early'], -1.0) == 0.0   # one-sided
    assert term(by['early'], -2.0) == pytest.approx(4.0)


def test_a_statistic_that_cannot_be_computed_costs_the_missing_penalty():
    by = {t.name: t for t in TARGETS}
    assert term(by['learned'], math.inf) == MISSING
    assert term(by['actions'], math.nan) == MISSING
    assert term(by['reward'], -1e9) == MISSING                   # capped
    assert loss_terms({**PAPER, 'learned': math.inf})['loss'] == MISSING


def test_the_fitted_ranges_are_inside_the_configuration_s_and_contain_the_profile():
    config = load(sets=['profile=hardware'])
    for p in PARAMETERS:
        assert p.low < p.high and p.step > 0
        load(sets=[f'{p.key}={p.low}', f'{p.key}={p.high}'])      # valid values
        assert p.low <= config[p.key] <= p.high, p.key
    assert set(calibrate.fitted_config({}).changed()) >= set(PROFILES['hardware'])


def _records(reward, actions, mated=True, losses=0):
    from cr_sim.trial import TRIAL_DTYPE
    e, t = reward.shape
    r = np.zeros((e, t), TRIAL_DTYPE)
    r['reward'] = reward[..., None]
    r['learning_steps'] = actions[..., None]
    r['mated'] = mated
    r['losses'] = losses
    r['learning_time'] = actions[..., None] * 0.2
    r['cumulative_learning_time'] = np.cumsum(r['learning_time'], axis=1)
    return r


def test_the_statistics_of_known_records():
    e, t = 4, 300
    reward = np.tile(np.where(np.arange(t) < 100, -0.5, 0.6), (e, 1))
    actions = np.tile(np.where(np.arange(t) < 100, 50.0, 10.0), (e, 1))
    s = statistics(_records(reward, actions))
    assert s['reward'] == pytest.approx(0.6) and s['actions'] == pytest.approx(10.0)
    assert s['time_100'] == pytest.approx(100 * 50 * 0.2)
    assert s['early'] == pytest.approx(-0.5)
    assert s['learned'] == first_crossing(moving_mean(reward.mean(axis=0), 5), 0.54)
    assert 100 < s['learned'] <= 105
    never = statistics(_records(np.full((e, t), -0.3), actions))
    assert never['learned'] == math.inf
    unmated = statistics(_records(reward, actions, mated=False))
    assert math.isnan(unmated['actions'])


def test_the_no_macro_condition_is_refused_while_fitting():
    with pytest.raises(ValueError, match='held out'):
        run_macros(load(sets=['profile=hardware']), 1, 0, 5, conditions=('no_macros',))
    with pytest.raises(ValueError, match='held out'):
        run_macros(load(sets=['profile=hardware']), 1, 0, 5, conditions=('macros', 'no_macros'))


@pytest.fixture(scope='module')
def tiny(tmp_path_factory):
    """A search of 3 evaluations (2 random, 1 TPE) of 2 experiments x 12 trials, capped at
    300 steps per trial; the best 2 again; the sensitivity of two values.
    """
    out = tmp_path_factory.mktemp('calibration')
    base = load(sets=['profile=hardware', 'trial.max_steps=300'])
    params = PARAMETERS[3:5]                       # the loss probability and the arena
    logs = []
    meta = calibrate.search(str(out), 3, runs=2, trials=12, startup=2, parameters=params,
                            base=base, log=logs.append)
    point = calibrate.select(str(out), top=2, runs=2, trials=12, parameters=params, base=base,
                             log=logs.append)
    rows = calibrate.sensitivity(str(out), point['values'], runs=2, trials=12,
                                 parameters=params, base=base, log=logs.append)
    return out, meta, point, rows, logs


def test_a_tiny_search_writes_every_evaluation_and_its_best(tiny):
    out, meta, _, _, logs = tiny
    with open(out / 'search.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 == meta['evaluations']
    assert meta['conditions'] == ['macros'] and meta['runs'] == 2 and meta['trials'] == 12
    for r in rows:
        for p in PARAMETERS[3:5]:
            assert p.low <= float(r[p.key]) <= p.high
        terms = {t.name: float(r[t.name]) for t in TARGETS}
        assert float(r['loss']) == pytest.approx(loss_terms(terms)['loss'], rel=1e-4)
    assert meta['best']['loss'] == pytest.approx(min(float(r['loss']) for r in rows), rel=1e-4)
    assert json.loads((out / 'search.json').read_text())['evaluations'] == 3
    assert len([x for x in logs if x.startswith('[')]) == 3


def test_a_search_resumes_from_its_journal(tiny):
    out = tiny[0]
    logs = []
    meta = calibrate.search(str(out), 3, runs=2, trials=12, startup=2,
                            parameters=PARAMETERS[3:5], log=logs.append)
    assert meta['evaluations'] == 3 and logs == []              # nothing ran again


def test_the_point_is_the_best_of_the_selection_on_other_seeds(tiny):
    out, _, point, _, _ = tiny
    with open(out / 'select.csv', newline='') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2
    assert point['loss'] == pytest.approx(min(float(r['loss']) for r in rows), rel=1e-4)
    assert point['seed'] == calibrate.SELECT_SEED != calibrate.FIT_SEED
    assert json.loads((out / 'point.json').read_text())['values'] == point['values']


def test_the_sensitivity_moves_one_value_at_a_time_within_its_range(tiny):
    _, _, point, rows, _ = tiny
    assert rows[0]['change'] == 'point'
    for r in rows[1:]:
        p = next(p for p in PARAMETERS if p.key == r['key'])
        assert p.low <= r['value'] <= p.high and r['value'] != point['values'][p.key]
        for other in PARAMETERS[3:5]:
            if other.key != p.key:
                assert r[other.key] == point['values'][other.key]
    assert 2 <= len(rows) - 1 <= 4


@pytest.mark.slow
def test_the_prediction_runs_both_conditions_and_reports_the_held_out_statistics(tmp_path):
    config = load(sets=['profile=hardware', 'trial.max_steps=300'])
    result = calibrate.predict(str(tmp_path), runs=2, n_boot=20, trials=(12, 8), config=config)
    assert result['config']['profile'] == 'hardware'
    assert set(result['macros']['objective']) >= {t.name for t in TARGETS} | {'loss'}
    held = result['no_macros']['held_out']
    assert held['trials'] == 8 and held['runs'] == 2
    for key in ('reward_first_20', 'losses_last_20', 'actions_per_mating_last_20',
                'learning_time_s', 'face_peak_last_20'):
        assert len(held[key]) == 3                                   # mean, CI low, CI high
    assert {c['key'] for c in result['claims']} >= {'H3', 'H5', 'H6', 'H7'}
    assert 'C1' not in {c['key'] for c in result['claims']}
    saved = json.loads((tmp_path / 'prediction.json').read_text())
    assert saved['no_macros']['held_out']['trials'] == 8
    assert (tmp_path / 'figures' / 'fig5_hardware.png').is_file()
    for condition in ('macros', 'no_macros'):
        assert (tmp_path / condition / 'trials.csv').is_file()
