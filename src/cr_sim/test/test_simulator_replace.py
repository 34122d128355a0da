"""A trial placed again (cr_sim.simulator, supervision): the same placement and the same draws
as the first time, whether the same simulator places it again or a new one is restored."""
import numpy as np

from cr_common.robots import RECEIVER, SENDER
from cr_sim.config import load
from cr_sim.simulator import Simulator

COMMANDS = ((0.05, 0.03), (0.02, 0.06))


def run_steps(sim: Simulator, n: int) -> list:
    """n control steps with fixed commands: what each robot sees and the channel's draws."""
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


def simulator_at(trial: int) -> Simulator:
    sim = simulator()
    for _ in range(trial + 1):
        sim.begin_trial()
    return sim
