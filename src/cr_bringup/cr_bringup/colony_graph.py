"""A colony's graph: the colony's simulator and the nodes of each robot namespace (cr_colony).

:func:`colony_nodes` gives the processes of a colony of ``robots`` robots (/cr1 ... /crN):
``colony_sim`` in the root namespace, and in each robot's the nodes of a robot: ``vision``
(cr_vision, ``mode:=colony``), ``colony_agent`` (its learner), ``wheels`` (cr_learner,
``mode:=colony``) and ``colony_ir_link``, all with the same configuration (a colony study's,
cr_evolution.config), seed and colony, so that the graph runs the array engine's colony of
that seed. The robots see through their cameras, so the configuration's packs are seen as a
camera sees them (``colony.pack_bearing=blob``, set first: a ``sets`` of ``centre`` is
refused). :func:`run_colony` starts them, waits for the
simulator to finish its steps, and stops the agents (each writes its learners on the way out);
``composed=True`` runs every node in one process (cr_bringup.container), with the same names,
topics and parameters.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
import time
from typing import Callable, Optional, Sequence

from cr_bringup.graph import config_file, new_auth_key, NodeSpec
from cr_bringup.graph_run import CONTAINER, start_graph
from cr_colony.params import vision_parameters
from cr_common.processes import exit_cause, ProcessGroup
from cr_evolution.config import load

SIMULATOR = 'colony_sim'


def recorded_topics(robots: int) -> list[str]:
    """What a colony's recorder must subscribe before the first step."""
    return ['/colony/population', '/clock', *(f'/cr{i + 1}/{t}' for i in range(robots) for t in (
        'colony/view', 'colony/sight', 'colony/event', 'colony/decision', 'cmd_vel',
        'battery_state', 'colony/genome'))]


def colony_nodes(robots: int, seed: int, steps: int, run_dir: os.PathLike, colony: int = 0,
                 sets: Sequence[str] = (), config: str = '', record: bool = False,
                 auth_key: Optional[str] = None, foxglove_port: Optional[int] = None,
                 mode: str = 'lockstep', real_time_factor: float = 1.0) -> list[NodeSpec]:
    """The simulator and the ``robots`` agents, their state files in ``run_dir``; ``record``:
    and the recorder (cr_bag), its bag ``run_dir/bag``, which the simulator waits for.
    ``auth_key``: the agents' IR key, hex (None: a new one, ``graph.new_auth_key``; '': none).
    ``foxglove_port``: and the live view (cr_bringup foxglove_bridge) on this port of localhost
    (0 = any free one), with ``config/foxglove_colony_layout.json``. ``mode``: ``lockstep``
    (the array engine's colony, step for step) or ``realtime`` (a step every 0.2 s /
    ``real_time_factor`` of wall time, whatever the agents have answered by then).
    """
    if auth_key is None:
        auth_key = new_auth_key()
    run_dir = Path(run_dir)
    sets = ['colony.pack_bearing=blob', f'colony.robots={robots}', *sets]
    configuration = load(str(config) or None, sets)
    vision = vision_parameters(configuration)
    wheels = {'mode': 'colony', 'watchdog_timeout': 0.0,
              'max_wheel_speed': float(configuration['world.max_wheel_speed']),
              'wheel_base': float(configuration['world.wheel_base'])}
    shared = {'config': str(config), 'sets': sets, 'seed': int(seed), 'colony': int(colony)}
    sim = {**shared, 'steps': int(steps), 'state_file': str(run_dir / 'world.npz'),
           'mode': mode, 'real_time_factor': float(real_time_factor)}
    recorder = []
    if record:
        recorder = [NodeSpec('recorder', 'cr_bag', 'recorder', '', {
            'output': str(run_dir / 'bag'), 'flush_topics': ['/colony/population'],
            'run_info': json.dumps({'kind': 'colony', 'robots': robots, 'seed': seed,
                                    'colony': colony, 'steps': steps, 'sets': sets},
                                   sort_keys=True)})]
        sim.update(recorder='/recorder', recorded_topics=recorded_topics(robots))
    specs = [NodeSpec(SIMULATOR, 'cr_colony', 'colony_sim', '', params=sim), *recorder]
    if foxglove_port is not None:
        specs.append(NodeSpec('foxglove_bridge', 'cr_bringup', 'foxglove_bridge', '',
                              {'port': int(foxglove_port)}))
    for i in range(robots):
        ns = f'cr{i + 1}'
        specs += [
            NodeSpec(f'{ns}/vision', 'cr_vision', 'vision', f'/{ns}', params=dict(vision)),
            NodeSpec(f'{ns}/colony_agent', 'cr_colony', 'colony_agent', f'/{ns}', params={
                **shared, 'robot': i, 'state_file': str(run_dir / f'{ns}_agent.npz')}),
            NodeSpec(f'{ns}/wheels', 'cr_learner', 'wheels', f'/{ns}', params=dict(wheels)),
            NodeSpec(f'{ns}/colony_ir_link', 'cr_colony', 'colony_ir_link', f'/{ns}', params={
                **shared, 'robot': i, 'auth_key': auth_key,
                'state_file': str(run_dir / f'{ns}_ir_link.npz')})]
    return specs


def run_colony(specs: Sequence[NodeSpec], run_dir: os.PathLike,
               timeout: Optional[float] = None,
               tick: Optional[Callable[[], None]] = None,
               composed: bool = False) -> dict[str, int]:
    """Run the graph until the simulator has done its steps; every process's exit code.
    RuntimeError naming the cause when a node ends before the simulator or the run takes more
    than ``timeout`` s. ``tick`` is called every 50 ms meanwhile. ``composed``: every node in
    one process, :data:`cr_bringup.graph_run.CONTAINER`, which ends with the simulator.
    """
    run_dir = Path(run_dir)
    group = ProcessGroup(run_dir / 'logs')
    end = None if timeout is None else time.monotonic() + timeout
    done = CONTAINER if composed else SIMULATOR
    try:
        start_graph(group, specs, run_dir, config_file('colony.yaml'), composed)
        while True:
            exited = group.exited()
            if exited.get(done) == 0:
                break
            if exited:
                name, code = next(iter(exited.items()))
                raise RuntimeError(f'{exit_cause(name, code, group.last_run_log(name))}\n'
                                   f'{group.last_run_log(name)[-3000:]}')
            if end is not None and time.monotonic() > end:
                raise RuntimeError(f'the colony did not finish within {timeout:.0f} s:\n'
                                   f'{group.last_run_log(done)[-3000:]}')
            if tick is not None:
                tick()
            time.sleep(0.05)
    finally:
        codes = group.stop()
    return codes
