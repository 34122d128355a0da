"""The launcher checks its arguments, its files and its ROS domain before it starts anything:
each refusal is one line on stderr and exit code 2, and no node, no run folder is made.

Every case runs ``cr_bringup.experiment.main`` in this process (the code that refuses is the
same); a few of them, one of each way of refusing (argparse, the configuration, a file, the
domain), also run as real ``python -m cr_bringup.experiment`` processes, side by side.
"""
import os
import subprocess
import sys

from cr_common.processes import claim_domain
import pytest

CASES = {
    # today's bug: a number too large for the simulator's parameter meant "no limit"
    'trials too large': (['--trials', '99999999999999999999'], '--trials'),
    'trials zero': (['--trials', '0'], '--trials'),
    'trials not a number': (['--trials', 'many'], '--trials'),
    'seed negative': (['--seed', '-1'], '--seed'),
    'seed too large': (['--seed', str(2**62 + 1)], '--seed'),
    'experiment too large': (['--experiment', str(2**32)], '--experiment'),
    'real-time factor nan': (['--real-time-factor', 'nan'], '--real-time-factor'),
    'real-time factor too large': (['--real-time-factor', '1000'], '--real-time-factor'),
    'timeout negative': (['--timeout', '-5'], '--timeout'),
    'timeout infinite': (['--timeout', 'inf'], '--timeout'),
    'unknown option': (['--trails', '3'], 'unrecognized'),
    'fault seed negative': (['--fault-seed', '-1'], '--fault-seed'),
    'retransmit-after zero': (['--retransmit-after', '0'], '--retransmit-after'),
    'fault probability above 1': (['--fault', 'drop=2'], "fault 'drop' is a probability"),
    'fault on no topic': (['--fault', '/nowhere:drop=0.1'], 'not a faultable topic'),
    'params file missing': (['--params-file', '{tmp}/none.yaml'], 'No such file'),
    'params file a directory': (['--params-file', '{tmp}'], '--params-file'),
    'params file not yaml': (['--params-file', '{tmp}/bad.yaml'], 'not valid YAML'),
    'params file a list': (['--params-file', '{tmp}/list.yaml'], 'not a ROS 2 parameter'),
    'params file without ros__parameters': (['--params-file', '{tmp}/flat.yaml'],
                                            'not a ROS 2 parameter'),
}


def _start(args, tmp_path, env=None):
    out = tmp_path / 'run'
    command = [sys.executable, '-m', 'cr_bringup.experiment', '--no-progress', '--no-record',
               '--out', str(out), *[a.format(tmp=tmp_path) for a in args]]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **(env or {})})


def _refused(proc, tmp_path, needle):
    out, err = proc.communicate(timeout=600)   # a loaded machine: generous
    lines = err.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, out, err)
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert needle in lines[0], lines[0]
    assert out == '', out                        # nothing started, nothing announced
    assert not (tmp_path / 'run').exists()
    return lines[0]


def _files(tmp_path):
    (tmp_path / 'bad.yaml').write_text('/**:\n  ros__parameters: [unclosed\n')
    (tmp_path / 'list.yaml').write_text('- 1\n- 2\n')
    (tmp_path / 'flat.yaml').write_text('/cr1/learner:\n  checkpoint_every: 5\n')


def _refused_in_process(args, tmp_path, needle, capsys):
    from cr_bringup.experiment import main
    argv = ['--no-progress', '--no-record', '--out', str(tmp_path / 'run'),
            *[a.format(tmp=tmp_path) for a in args]]
    try:
        code = main(argv)
    except SystemExit as stop:             # argparse's refusal
        code = stop.code
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (code, out, err)
    assert len(lines) == 1 and 'Traceback' not in err, err
    assert needle in lines[0], lines[0]
    assert out == '', out                        # nothing started, nothing announced
    assert not (tmp_path / 'run').exists()


@pytest.mark.parametrize('name', CASES)
def test_a_bad_argument_or_file_is_refused_in_one_line(name, tmp_path, capsys):
    _files(tmp_path)
    args, needle = CASES[name]
    _refused_in_process(args, tmp_path, needle, capsys)


#: one case of each way of refusing, as real processes
PROCESS_CASES = ('trials too large', 'fault on no topic', 'params file not yaml')


@pytest.mark.slow
def test_a_refusing_process_says_one_line_and_exits_2(tmp_path):
    _files(tmp_path)
    procs = {name: _start(CASES[name][0], tmp_path) for name in PROCESS_CASES}
    procs['domain'] = _start(['--trials', '2'], tmp_path, {'ROS_DOMAIN_ID': '300'})
    for name, proc in procs.items():
        _refused(proc, tmp_path, CASES[name][1] if name in CASES else
                 'ROS_DOMAIN_ID must be an integer in [0, 232]')


@pytest.mark.slow
def test_a_domain_held_by_another_run_is_refused_in_one_line(tmp_path):
    held = 231                    # a run holds this id (the lock a second launcher would meet)
    try:
        lock = claim_domain(held)
    except Exception:  # noqa: BLE001 -- another test run holds it: that is the case too
        lock = None
    try:
        busy = _start(['--trials', '2', '--isolated-domain'], tmp_path,
                      {'CR_ROS_DOMAIN_ID': str(held)})
        line = _refused(busy, tmp_path, f'ROS_DOMAIN_ID {held} is held by another run')
        assert 'every ROS_DOMAIN_ID' not in line
    finally:
        if lock is not None:
            lock.close()


@pytest.mark.parametrize('variable', ['CR_ROS_DOMAIN_ID', 'ROS_DOMAIN_ID'])
@pytest.mark.parametrize('value', ['abc', '300', '-1'])
def test_a_domain_id_that_is_not_one_is_refused_in_one_line(
        tmp_path, variable, value, monkeypatch, capsys):
    """The id --isolated-domain is given (CR_ROS_DOMAIN_ID), or the environment's."""
    isolated = ['--isolated-domain'] if variable == 'CR_ROS_DOMAIN_ID' else []
    monkeypatch.setenv(variable, value)
    _refused_in_process(['--trials', '2', *isolated], tmp_path,
                        'ROS_DOMAIN_ID must be an integer in [0, 232]', capsys)


def test_a_valid_params_file_passes_the_check(tmp_path):
    from cr_bringup.experiment_args import check_params_file
    from cr_bringup.graph import default_params_file
    check_params_file(default_params_file())
    with pytest.raises(ValueError, match='No such file'):
        check_params_file(tmp_path / 'none.yaml')
