"""A trial placed again (cr_sim.simulator, supervision): the same placement and the same draws
as the first time, whether the same simulator places it again or a new one is restored; and
the state file a new one is restored from, refused in one line when it is not one.
"""
import json

from cr_common.processes import ProcessGroup, ros_args
from cr_common.robots import RECEIVER, SENDER
from cr_sim.config import load
from cr_sim.simulator import read_state, Simulator, write_state
import numpy as np
import pytest

COMMANDS = ((0.05, 0.03), (0.02, 0.06))


def run_steps(sim: Simulator, n: int) -> list:
    """``n`` control steps with fixed commands: what each robot sees and the channel's draws."""
    seen = []
    for _ in range(n):
        states = [sim.state(i) for i in (SENDER, RECEIVER)]
        for i in (SENDER, RECEIVER):
            sim.frame_taken(i)
        seen.append((repr(states), sim.passes(SENDER), sim.passes(RECEIVER),
                     sim.poses.tobytes()))
        sim.drive(COMMANDS, 0.2)
    return seen


def simulator() -> Simulator:
    return Simulator(load().task('analytic'), seed=3, experiment=0, trials=10)


def test_a_trial_placed_again_runs_as_it_ran_the_first_time():
    sim = simulator()
    sim.begin_trial()
    run_steps(sim, 7)                      # trial 0
    sim.begin_trial()                      # trial 1, from step 7
    first = run_steps(sim, 12)
    sim.replace_trial()                    # stopped after 12 steps: placed again
    assert (sim.trial, sim.trial_steps, sim.step, sim.frames) == (1, 0, 7, [7, 7])
    assert run_steps(sim, 12) == first


def test_a_new_simulator_restored_at_a_trial_start_places_it_as_the_first_did():
    sim = simulator()
    sim.begin_trial()
    run_steps(sim, 5)
    sim.begin_trial()
    state = sim.counters()
    expected = run_steps(sim, 9)
    again = simulator()
    again.restore(state['trial'], state['step'], state['frames'])
    assert np.array_equal(again.poses, simulator_at(1).poses)
    assert run_steps(again, 9) == expected


def test_an_ended_trial_is_placed_again_as_it_ran_by_its_simulator_or_a_restored_one():
    """A learner that did not run a trial the simulator ended (it was started again after
    the END) has it placed again: by the same simulator, or by a new one restored from the
    state file of the END, which holds where the trial began.
    """
    sim = simulator()
    sim.begin_trial()
    run_steps(sim, 4)
    sim.begin_trial()                      # trial 1, from step 4
    start = sim.counters()
    first = run_steps(sim, 10)             # ... then it ends
    ended = (sim.trial, sim.step, list(sim.frames))
    sim.replace_trial()
    assert run_steps(sim, 10) == first
    again = simulator()
    again.restore(*ended, begin=False, start=(start['step'], start['frames']))
    again.replace_trial()
    assert (again.trial, again.step, again.frames) == (1, 4, [4, 4])
    assert run_steps(again, 10) == first


def simulator_at(trial: int) -> Simulator:
    sim = simulator()
    for _ in range(trial + 1):
        sim.begin_trial()
    return sim


RUNNING = {'phase': 'running', 'clock_ns': 4_200_000_000, 'trials': 1, 'replaced': 0,
           'trial': 1, 'step': 7, 'frames': [7, 7],
           'last_end': {'trial': 0, 'steps': 7, 'truncated': False, 'stamp_ns': 1_600_000_000}}
ENDED = {'phase': 'between_trials', 'clock_ns': 6_600_000_000, 'trials': 2, 'replaced': 1,
         'trial': 1, 'step': 19, 'frames': [19, 19], 'steps': 12, 'truncated': False,
         'start_step': 7, 'start_frames': [7, 7]}


@pytest.mark.parametrize('state', [RUNNING, ENDED])
def test_a_state_file_reads_back_as_written(tmp_path, state):
    path = str(tmp_path / 'simulator_state.json')
    write_state(path, state)
    assert read_state(path) == state
    assert not (tmp_path / 'simulator_state.json.tmp').exists()


def corrupt_files() -> dict:
    text = json.dumps(ENDED).encode()
    return {
        'empty': (b'', 'truncated or corrupt'),
        'truncated': (text[:len(text) // 2], 'truncated or corrupt'),
        'garbage': (bytes(range(256)), 'truncated or corrupt'),
        'a list': (b'[1, 2]', 'a JSON list, not an object'),
        'another phase': (text.replace(b'between_trials', b'finished'), "phase 'finished'"),
        'a field missing': (json.dumps({k: v for k, v in RUNNING.items() if k != 'step'})
                            .encode(), 'lacks step'),
        'a count negative': (json.dumps({**RUNNING, 'trial': -3}).encode(), 'trial -3'),
        'a count a string': (json.dumps({**RUNNING, 'clock_ns': '42'}).encode(), "clock_ns '42'"),
        'a count a float': (json.dumps({**RUNNING, 'step': 7.5}).encode(), 'step 7.5'),
        'a count a bool': (json.dumps({**RUNNING, 'replaced': True}).encode(), 'replaced True'),
        'three frames': (json.dumps({**RUNNING, 'frames': [1, 2, 3]}).encode(),
                         'frames [1, 2, 3]'),
        'one start frame': (json.dumps({**ENDED, 'start_frames': [7]}).encode(),
                            'start_frames [7]'),
        'truncated not a bool': (json.dumps({**ENDED, 'truncated': 'no'}).encode(),
                                 "truncated 'no'"),
        'last END not one': (json.dumps({**RUNNING, 'last_end': [0, 7]}).encode(),
                             'last_end [0, 7]'),
        'last END a count negative': (json.dumps(
            {**RUNNING, 'last_end': {**RUNNING['last_end'], 'steps': -1}}).encode(),
            'last_end steps -1'),
        'last END truncated not a bool': (json.dumps(
            {**RUNNING, 'last_end': {**RUNNING['last_end'], 'truncated': 1}}).encode(),
            'last_end truncated 1'),
    }


@pytest.mark.parametrize('case', list(corrupt_files()))
def test_a_state_file_that_is_not_one_is_refused_saying_why(tmp_path, case):
    data, why = corrupt_files()[case]
    path = tmp_path / 'simulator_state.json'
    path.write_bytes(data)
    with pytest.raises(ValueError) as err:
        read_state(str(path))
    assert why in str(err.value) and '\n' not in str(err.value)


@pytest.mark.ros
def test_a_simulator_resumed_from_a_corrupt_state_file_stops_in_one_line(tmp_path):
    """What a supervised restart meets after a disk fault: exit code 2 and one [FATAL] line
    (cr_common.node.run, as for a refused parameter), no traceback.
    """
    state = tmp_path / 'simulator_state.json'
    state.write_bytes(json.dumps(RUNNING).encode()[:30])
    with ProcessGroup(tmp_path / 'logs') as group:
        group.start('simulator', 'cr_sim', 'simulator', ros_args(params={
            'state_file': str(state), 'resume': True, 'trials': 3}))
        code = group.wait('simulator', timeout=120)
        log = group.log_text('simulator')
    assert code == 2, log
    assert 'Traceback' not in log, log
    fatal = [line for line in log.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, log
    assert fatal[0].startswith(f"[FATAL] invalid state_file '{state}': it is not a state file "
                               '(truncated or corrupt): '), log
    assert fatal[0].endswith('; delete it to start afresh'), log
