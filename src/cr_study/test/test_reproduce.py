"""The reproduce command line."""
import json
import os
import subprocess
import sys

import pytest

from cr_study.reproduce import build_parser, main


def test_defaults_reproduce_the_paper():
    a = build_parser().parse_args([])
    assert (a.runs, a.trials, a.workers, a.seed, a.vision) == (50, 300, 2, 0, 'analytic')
    assert a.conditions == [['macros', 'no_macros']]


@pytest.mark.parametrize('argv', [
    ['--runs', '-1'], ['--runs', '0'], ['--trials', 'x'], ['--workers', '-2'],
    ['--vision', 'magic'], ['--conditions', 'macros,bogus'], ['--seed', '-5'],
])
def test_bad_arguments_exit_2(argv, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        main(argv + ['--out', str(tmp_path)])
    assert e.value.code == 2
    assert 'error' in capsys.readouterr().err


def test_unwritable_out_exits_2(tmp_path, capsys):
    f = tmp_path / 'file'
    f.write_text('x')
    with pytest.raises(SystemExit) as e:
        main(['--out', str(f)])
    assert e.value.code == 2
    assert 'not a directory' in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        main(['--out', str(f / 'below')])
    assert e.value.code == 2
    assert 'not writable' in capsys.readouterr().err
    if os.geteuid() != 0:
        ro = tmp_path / 'ro'
        ro.mkdir()
        ro.chmod(0o500)
        with pytest.raises(SystemExit) as e:
            main(['--out', str(ro)])
        assert e.value.code == 2


def test_small_run(tmp_path, capsys):
    rc = main(['--runs', '2', '--trials', '3', '--out', str(tmp_path), '--workers', '1',
               '--quiet', '--conditions', 'macros', 'no_macros', '--bootstrap', '50',
               '--max-steps', '1500'])
    assert rc == 0
    out = capsys.readouterr().out
    assert 'claim' in out and 'verdict' in out and 'trials.csv' in out
    summary = json.loads((tmp_path / 'summary.json').read_text())
    settings = summary['run']['settings']
    assert settings['runs'] == 2 and settings['trials'] == 3
    assert (tmp_path / 'fig3_reward.png').exists()


def test_python_dash_m(tmp_path):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path), MPLBACKEND='Agg')
    p = subprocess.run([sys.executable, '-m', 'cr_study.reproduce', '--runs', '1', '--trials',
                        '1', '--out', str(tmp_path), '--workers', '0', '--no-plots',
                        '--conditions', 'macros', '--bootstrap', '20', '--max-steps', '1500'],
                       capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 0, p.stderr
    assert 'summary.json' in p.stdout
    p = subprocess.run([sys.executable, '-m', 'cr_study.reproduce', '--runs', '-3'],
                       capture_output=True, text=True, env=env, timeout=60)
    assert p.returncode == 2 and 'must be >= 1' in p.stderr


def test_ros_free():
    code = ('import sys, cr_sim.trial, cr_sim.simulator, cr_learner.agent, cr_study.batch, '
            'cr_study.plots, cr_study.claims, cr_study.results, cr_sim.pettingzoo_env, '
            'cr_study.reproduce, cr_bag.schema, cr_bag.writer, cr_bag.reader, cr_bag.reindex, '
            'cr_bag.info, cr_bag.analysis, cr_bag.render, cr_bag.cli; '
            'assert not any(m == "rclpy" or m.startswith("rclpy.") for m in sys.modules)')
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, env=env,
                       timeout=120)
    assert p.returncode == 0, p.stderr
