"""Compile every kernel the batch engine and the nodes use, once, into numba's disk cache.

    python -m cr_study.warm

The set-up runs this after a build, so that the first experiment -- and each of the graph's
processes, which would otherwise compile the same kernels at once on a fresh machine -- only
loads compiled code. A second run finds everything cached and takes a few seconds.
"""
from __future__ import annotations

import sys
import time


def main() -> int:
    t0 = time.perf_counter()
    from cr_common.observation import Feature, NOTHING_SEEN, VisualState
    from cr_ir_link.geometry import HARDWARE_PROFILE, in_cone, transmit
    from cr_learner.agent import Agent
    from cr_learner.config import LearnerConfig
    from cr_sim.simulator import Simulator
    from cr_sim.trial import run_trials, TaskConfig, Timing
    from cr_vision.blobs import extract_blobs
    from cr_vision.visual_state import state_from_blobs
    import numpy as np

    learners = (LearnerConfig(role='sender'), LearnerConfig(role='receiver'))
    for task in (TaskConfig(max_steps_per_trial=50),
                 TaskConfig(max_steps_per_trial=20, vision='rendered'),
                 TaskConfig(max_steps_per_trial=50, timing=Timing(phase=(0.0, 0.1)))):
        run_trials(task, learners, 0, [0], 1)
    for config in learners + (LearnerConfig(use_macros=False),):
        agent = Agent(config, 0)
        for state in (VisualState(Feature.FACE, 0.5, 0.5), NOTHING_SEEN,
                      VisualState(Feature.LED, 0.2, 0.8)):
            agent.step(state)
        agent.mated()
        agent.begin_trial()
    sim = Simulator(TaskConfig(), 0, 0, 1)
    sim.begin_trial()
    for robot in (0, 1):
        state_from_blobs(extract_blobs(sim.image(robot)), 261.0)
        sim.state(robot)
        sim.frame_taken(robot)
    sim.passes(0)
    sim.drive(np.zeros((2, 2)), 0.2)
    pose_a, pose_b = (0.0, 0.0, 0.0), (0.5, 0.0, 3.14)
    transmit(pose_a, pose_b, HARDWARE_PROFILE, 0.5)
    in_cone(pose_a, pose_b)
    # a colony: the array engine, and its world and agents apart (the colony's graph)
    from cr_evolution.agent import ColonyAgent
    from cr_evolution.colony import ColonyBatch
    from cr_evolution.config import load
    from cr_evolution.world import ColonyWorld
    colony = load(sets=['colony.robots=2'])
    ColonyBatch(colony, 0, [0], 5).run(chunk=5)
    world = ColonyWorld(colony, 0, 0, 5)
    agents = [ColonyAgent(colony, 0, 0) for _ in range(world.n_robots)]
    for robot, agent, genes in world.agents_born():
        agents[robot].born(genes, agent)
    for _ in range(2):
        world.decisions([(i, *agents[i].step(e, v)) for i, e, v in world.observe()])
    agents[0].mated()
    agents[0].captured()
    # the colony's graph: its robots' camera images, packs seen as a camera sees them
    from cr_sim.colony_camera import new_image, render_view
    graph = ColonyBatch(load(sets=['colony.robots=2', 'colony.pack_bearing=blob']), 0, [0], 5)
    graph.run(chunk=5)
    render_view(graph.poses[0], 0, graph.seen[0, 0], graph.batteries[0], graph.cp,
                graph.camera, 0, 0, 0, np.zeros((3, 4)), new_image(graph.camera))
    print(f'warm: compiled kernels ready in {time.perf_counter() - t0:.1f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())
