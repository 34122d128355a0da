"""python -m cr_study.evolve: the command, its outputs, resuming, Ray, refusals."""
import csv
import json

from cr_evolution.config import load
from cr_study.evolve import evolve, main
import pytest

SETS = ['--set', 'evolution.report_steps=500', '--set', 'colony.mating_refractory=100']


def _rows(path):
    with open(path / 'generations.csv', newline='') as f:
        return list(csv.DictReader(f))


def test_the_command_writes_the_run_folder_and_resumes_it(tmp_path, capsys):
    out = tmp_path / 'run'
    argv = ['--colonies', '3', '--robots', '4', '--steps', '1500', '--out', str(out),
            '--workers', '2', '--quiet', '--checkpoint', '500'] + SETS
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert '3 colonies x 4 robots x 1500 steps' in text and 'matings_per_robot_hour' in text
    rows = _rows(out)
    assert len(rows) == 3 * 3 and {r['colony'] for r in rows} == {'0', '1', '2'}
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['final']['population']['colonies'] == 3
    assert (out / 'evolution.png').is_file() and (out / 'genomes.npz').is_file()
    assert main(argv) == 0                 # everything finished: resumed, nothing run again
    assert _rows(out) == rows


def test_chunks_and_workers_do_not_change_a_colony(tmp_path):
    config = load(sets=['evolution.report_steps=500', 'colony.robots=4'])
    one = evolve(config, 0, 2, 1000, str(tmp_path / 'a'), workers=1, progress=False,
                 plots=False)
    two = evolve(config, 0, 2, 1000, str(tmp_path / 'b'), workers=2, chunk=1, progress=False,
                 plots=False)
    assert _rows(tmp_path / 'a') == _rows(tmp_path / 'b')
    assert one['totals'] == two['totals']


def test_ray_gives_the_same_rows(tmp_path):
    pytest.importorskip('ray')
    config = load(sets=['evolution.report_steps=500', 'colony.robots=3'])
    evolve(config, 0, 2, 1000, str(tmp_path / 'local'), workers=1, progress=False, plots=False)
    evolve(config, 0, 2, 1000, str(tmp_path / 'ray'), workers=1, chunk=1, ray_address=None,
           progress=False, plots=False)
    import ray
    ray.shutdown()
    assert _rows(tmp_path / 'local') == _rows(tmp_path / 'ray')


@pytest.mark.parametrize('argv, message', [
    (['--robots', '1'], 'colony.robots: must be in [2, 200] robots, got 1'),
    (['--robots', '4', '--set', 'colony.drain_per_second=-1'],
     'colony.drain_per_second: must be in [0.0, 0.1]'),
    (['--robots', '4', '--set', 'evolution.mutation_rate=2'],
     'evolution.mutation_rate: must be in [0.0, 1.0]'),
])
def test_bad_configuration_exits_2_with_one_line(argv, message, capsys, tmp_path):
    assert main(['--colonies', '2', '--steps', '5000', '--out', str(tmp_path)] + argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and '\n' not in err
