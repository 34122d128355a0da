"""The sweep: cells validated before anything runs, local and Ray give the same table, reruns
skip finished cells.
"""
import csv
import json

from cr_sim.config import load
from cr_study.sweep import main, read_spec, run_sweep
import pytest

SPEC = """runs: 3
trials: 20
seed: 4
base: {trial.max_steps: 600}
factors:
  world.arena_size: [2.0, 3.0]
  learner.alpha: [0.1, 0.2]
"""


def table(path):
    with open(path / 'table.csv', newline='') as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope='module')
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp('local')
    spec_path = out / 'spec.yaml'
    spec_path.write_text(SPEC)
    spec = read_spec(str(spec_path))
    run_sweep(spec, str(out / 'run'), workers=2, progress=False, n_boot=50, plots=True)
    return spec, out


def test_cells_are_the_base_and_each_factor_value(local):
    spec, _ = local
    assert [c.name for c in spec.cells] == ['base', 'world.arena_size=2', 'world.arena_size=3',
                                            'learner.alpha=0.1', 'learner.alpha=0.2']
    assert spec.cells[2].config['world.arena_size'] == 3.0
    assert spec.cells[2].config['trial.max_steps'] == 600        # the base is kept


def test_a_grid_is_every_combination_of_its_values(tmp_path):
    spec = tmp_path / 'spec.yaml'
    spec.write_text('runs: 2\ntrials: 5\ninclude_base: false\n'
                    'grid:\n  learner.beta_max: [10.0, 100.0]\n'
                    '  camera.loss_probability: [0.0, 0.03, 0.1]\n')
    cells = read_spec(str(spec)).cells
    assert len(cells) == 6
    assert {(c.config['learner.beta_max'], c.config['camera.loss_probability'])
            for c in cells} == {(b, p) for b in (10.0, 100.0) for p in (0.0, 0.03, 0.1)}


def test_the_study_counts_what_it_cost(local):
    _, out = local
    meta = json.loads((out / 'run' / 'sweep.json').read_text())
    assert meta['steps'] > 5 * 2 * 3 * 20 and meta['worker_seconds'] > 0
    assert meta['real_time_factor_per_worker'] == pytest.approx(
        meta['steps'] * 0.2 / meta['worker_seconds'])


def test_the_table_has_a_row_per_cell_and_condition_with_the_claims(local):
    _, out = local
    rows = table(out / 'run')
    assert len(rows) == 5 * 2
    assert {r['condition'] for r in rows} == {'macros', 'no_macros'}
    for r in rows:
        assert r['C1'] != '' and r['C1_low'] != '' and r['reward_last_100'] != ''
    assert (out / 'run' / 'forest_c1.png').stat().st_size > 0
    assert list((out / 'run').glob('fig3_*.png'))


def test_a_rerun_skips_every_finished_cell(local):
    spec, out = local
    before = {p: p.stat().st_mtime_ns for p in (out / 'run' / 'cells').glob('*/records.npz')}
    run_sweep(spec, str(out / 'run'), workers=2, progress=False, n_boot=50, plots=False)
    after = {p: p.stat().st_mtime_ns for p in (out / 'run' / 'cells').glob('*/records.npz')}
    assert before == after and len(before) == 5
    assert json.loads((out / 'run' / 'sweep.json').read_text())['run_now'] == 0


@pytest.mark.slow
def test_ray_gives_the_same_table(local):
    spec, out = local
    run_sweep(spec, str(out / 'ray'), ray_address=None, progress=False, n_boot=50, plots=False)
    import ray
    ray.shutdown()
    assert table(out / 'ray') == table(out / 'run')


@pytest.mark.parametrize('bad,message', [
    ('factors:\n  world.arnea_size: [2.0]\n', 'unknown configuration key'),
    ('factors:\n  world.arena_size: [0.5]\n', 'world.arena_size: must be in [1.0, 10.0]'),
    ('combinations:\n  - {ir.range: 9.0}\n', 'ir.range: must be in [0.3, 2.0]'),
    ('runs: 0\n', 'runs must be an integer'),
    ('colour: red\n', 'unknown spec key'),
    ('grid:\n  ir.range: []\n', 'grid: a mapping of keys'),
])
def test_a_bad_spec_is_refused_before_anything_runs(tmp_path, capsys, bad, message):
    spec = tmp_path / 'spec.yaml'
    spec.write_text(bad)
    assert main([str(spec), '--out', str(tmp_path / 'out')]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / 'out').exists()


def test_a_bad_configuration_names_the_key_and_its_range():
    with pytest.raises(ValueError, match=r'camera.loss_probability: must be in \[0.0, 0.9\]'):
        load(sets=['camera.loss_probability=1.5'])
    with pytest.raises(ValueError, match='unknown configuration key'):
        load(sets=['learner.alpah=0.2'])
