"""Claims table: verdict rules and operational tests on synthetic data."""
import math
import warnings

from cr_study.claims import (ConditionData, DOES_NOT, evaluate, first_crossing, format_table,
                             INCONCLUSIVE, Measurement, moving_mean, REPRODUCES, t975, t_interval,
                             verdict)
import numpy as np
import pytest


def synth(name, E=20, T=300, learns=True, seed=0, peak=True):
    """A condition that behaves like the paper's claim (learns=True: macros) or fails."""
    rng = np.random.default_rng(seed)
    k = np.arange(T)
    if learns:
        lam = 3.0 * np.exp(-k / 20.0) + 0.05          # losses per trial
        actions_mean = 20.0 + 60.0 * np.exp(-k / 30.0)
    else:
        lam = 3.5 - 2.0 * k / T                        # slowly improving, still losing
        actions_mean = np.full(T, 50.0)
    losses = rng.poisson(lam, size=(E, T))
    mated = np.ones((E, T), bool)
    reward = 1.0 - losses
    actions = np.maximum(1, rng.poisson(actions_mean, size=(E, T)))
    lt = actions * 0.2 * (700.0 / (0.2 * actions[:, :70].sum(axis=1).mean()))
    face = np.zeros((E, T, 5, 5), np.int64)
    face[:] = rng.poisson(3.0, size=(E, T, 5, 5))
    if peak:
        face[:, T // 2:, 2, 2] += 200
    return ConditionData(name, np.arange(E), reward.astype(float),
                         reward.astype(float) + rng.normal(0, 0.05, (E, T)), actions.astype(float),
                         actions.astype(float), lt, np.cumsum(lt, axis=1), mated,
                         np.zeros((E, T), bool), face)


def by_key(rows):
    return {(r['key'], r['condition']): r for r in rows}


def test_verdict_rules():
    m = lambda v, lo, hi: Measurement(v, lo, hi)  # noqa: E731
    assert verdict('band', (15, 25), m(20, 18, 22)) == REPRODUCES
    assert verdict('band', (15, 25), m(24, 23, 30)) == REPRODUCES
    assert verdict('band', (15, 25), m(27, 24, 30)) == INCONCLUSIVE    # borderline
    assert verdict('band', (15, 25), m(40, 35, 45)) == DOES_NOT
    assert verdict('band', (15, 25), m(20, 0, 60)) == INCONCLUSIVE      # too wide to tell
    assert verdict('band', (15, 25), m(20, math.nan, math.nan)) == INCONCLUSIVE
    assert verdict('band', (56, 94), m(math.inf, 200, math.inf)) == DOES_NOT
    assert verdict('band', (56, 94), m(80, 60, math.inf)) == INCONCLUSIVE
    assert verdict('below', (-1,), m(-2, -2.5, -1.5)) == REPRODUCES
    assert verdict('below', (-1,), m(0, -0.5, 0.5)) == DOES_NOT
    assert verdict('below', (-1,), m(-1, -1.5, -0.5)) == INCONCLUSIVE
    assert verdict('above', (0,), m(1, 0.5, 1.5)) == REPRODUCES
    assert verdict('above', (0,), m(-1, -1.5, -0.5)) == DOES_NOT
    assert verdict('above', (0,), m(0, -1, 1)) == INCONCLUSIVE
    assert verdict('peak', (0.2,), m(0.5, 0.4, 0.6), (2, 1)) == REPRODUCES
    assert verdict('peak', (0.2,), m(0.5, 0.4, 0.6), (3, 1)) == DOES_NOT
    assert verdict('peak', (0.2,), m(0.1, 0.05, 0.15), (2, 1)) == DOES_NOT
    assert verdict('peak', (0.2,), m(0.25, 0.15, 0.3), (2, 1)) == INCONCLUSIVE


def test_statistics_helpers():
    assert t975(1) == pytest.approx(12.706)
    assert t975(49) == pytest.approx(2.0096, abs=2e-3)
    assert t975(1000) == pytest.approx(1.9623, abs=1e-3)
    m, lo, hi = t_interval([1.0, 2.0, 3.0])
    assert m == 2.0 and lo == pytest.approx(2 - 4.303 / math.sqrt(3)) and hi > 3
    assert math.isnan(t_interval([1.0])[1])
    np.testing.assert_allclose(moving_mean(np.array([1, 2, 3, 4.0]), 2), [1, 1.5, 2.5, 3.5])
    assert first_crossing(np.array([0, 0.5, 0.9, 0.7]), 0.8) == 3
    assert first_crossing(np.array([0, 0.5]), 0.8) == math.inf


def test_paper_like_data_reproduces_every_claim():
    data = {'macros': synth('macros', learns=True),
            'no_macros': synth('no_macros', learns=False, seed=1, peak=False)}
    rows = by_key(evaluate(data, n_boot=300))
    for key in ('M1', 'M2', 'M3', 'M4', 'M5'):
        assert rows[(key, 'macros')]['verdict'] == REPRODUCES, rows[(key, 'macros')]
    for key in ('N1', 'N2', 'N3', 'N4'):
        assert rows[(key, 'no_macros')]['verdict'] == REPRODUCES, rows[(key, 'no_macros')]
    assert rows[('C1', 'both')]['verdict'] == REPRODUCES
    assert rows[('S1', 'macros')]['verdict'] == REPRODUCES
    text = format_table(list(rows.values()))
    assert 'M1' in text and 'reproduces' in text


def test_swapped_data_does_not_reproduce():
    # the failing learner labelled "macros", the learning one "no_macros"
    data = {'macros': synth('macros', learns=False, peak=False),
            'no_macros': synth('no_macros', learns=True, seed=1)}
    rows = by_key(evaluate(data, n_boot=300))
    for key in ('M1', 'M3', 'M4', 'M5'):
        assert rows[(key, 'macros')]['verdict'] == DOES_NOT, rows[(key, 'macros')]
    assert rows[('M1', 'macros')]['value'] == 'inf'       # never reached
    for key in ('N1', 'N3', 'N4'):
        assert rows[(key, 'no_macros')]['verdict'] == DOES_NOT, rows[(key, 'no_macros')]
    assert rows[('C1', 'both')]['verdict'] == DOES_NOT


def test_one_experiment_is_inconclusive_and_missing_conditions_are_listed():
    rows = by_key(evaluate({'macros': synth('macros', E=1)}, n_boot=50))
    assert rows[('M3', 'macros')]['verdict'] == INCONCLUSIVE
    assert rows[('M1', 'macros')]['verdict'] == INCONCLUSIVE
    assert rows[('N1', 'no_macros')]['verdict'] == 'not run'
    assert rows[('C1', 'both')]['verdict'] == 'not run'


def test_evaluate_is_reproducible():
    data = {'macros': synth('macros', E=5)}
    assert evaluate(data, n_boot=100) == evaluate(data, n_boot=100)


def cut(d: ConditionData, trials: int) -> ConditionData:
    """``d``'s first ``trials`` trials: a run stopped early."""
    return ConditionData(d.name, d.seeds, *(getattr(d, f)[:, :trials] for f in (
        'reward', 'reward_r', 'actions', 'actions_r', 'learning_time', 'cum_learning_time',
        'mated', 'truncated', 'face')))


def stopped_early(trials: int, E: int = 2) -> dict:
    return {'macros': cut(synth('macros', E=E, T=100), trials),
            'no_macros': cut(synth('no_macros', E=E, T=100, learns=False, seed=1), trials)}


@pytest.mark.parametrize('profile', ['simulation', 'hardware'])
@pytest.mark.parametrize('E', [1, 2])
def test_a_run_of_zero_trials_says_so_for_each_claim(profile, E):
    with warnings.catch_warnings():
        warnings.simplefilter('error')          # no NaN noise either
        rows = evaluate(stopped_early(0, E), n_boot=20, profile=profile)
        table = format_table(rows)
    assert rows and all(r['verdict'] == INCONCLUSIVE and r['value'] is None for r in rows)
    for r in rows:
        assert r['note'].startswith('too few trials: the test needs at least '), r
        assert r['note'].endswith(', the run has 0'), r
        assert f"  {r['key']} ({r['condition']}): too few trials" in table


@pytest.mark.parametrize('profile', ['simulation', 'hardware'])
@pytest.mark.parametrize('trials', [1, 2, 40])
def test_fewer_trials_than_a_claim_needs_say_so_and_the_others_are_measured(profile, trials):
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        rows = by_key(evaluate(stopped_early(trials), n_boot=20, profile=profile))
    needs = {('N2', 'no_macros'): 2, ('H5', 'both'): 64, ('H6', 'no_macros'): 64}
    for key, r in rows.items():
        need = needs.get(key, 1)
        if trials < need:
            assert r['verdict'] == INCONCLUSIVE and r['value'] is None, r
            assert r['note'] == (f'too few trials: the test needs at least {need}, the run has '
                                 f'{trials}'), r
        else:
            assert 'too few trials' not in r['note'], r
            assert r['value'] is not None or r['verdict'] == INCONCLUSIVE, r


def test_the_summary_of_a_run_stopped_before_its_first_trial_ended(tmp_path):
    """What the launcher writes when a stop came before any trial ended (issue 22, item 6)."""
    from cr_sim.trial import TRIAL_DTYPE
    from cr_study.results import write_run
    none = np.zeros((1, 0), TRIAL_DTYPE)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)     # as the launcher does
        summary = write_run(str(tmp_path), {'macros': (0, [0], none),
                                            'no_macros': (0, [0], none)},
                            {'kind': 'graph', 'seed': 0}, n_boot=20)
    assert {r['verdict'] for r in summary['claims']} == {INCONCLUSIVE}
    assert (tmp_path / 'summary.json').is_file()
