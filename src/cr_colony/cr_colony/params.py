"""The parameters every node of a colony's graph shares: its configuration, seed and colony."""
from __future__ import annotations

from cr_common.node import int_param, param, ParameterError
from cr_evolution.config import load
from cr_sim import colony as colony_world
from cr_sim.simulator import MAX_SEED


def namespaces(n: int) -> list[str]:
    """The namespaces of a colony of ``n`` robots: /cr1 ... /crN (robot i is /cr{i+1})."""
    return [f'/cr{i + 1}' for i in range(n)]


def colony_configuration(node):
    """Declare ``config`` (a colony study's YAML file, cr_evolution.config; '' = the
    defaults), ``sets`` (``key=value`` overrides), ``seed`` and ``colony`` (which colony of
    the study: its draws); the validated configuration, the seed and the colony.
    ParameterError naming the bad key and its range.
    """
    path = param(node, 'config', '', "the colony study's configuration, YAML ('' = defaults)")
    sets = param(node, 'sets', [''], "key=value overrides of the configuration ('' = none)")
    seed = int_param(node, 'seed', 0, 0, MAX_SEED, "the study's seed (draw addresses)")
    colony = int_param(node, 'colony', 0, 0, 10 ** 6, 'the colony of the study (its draws)')
    try:
        config = load(path or None, [s for s in sets if s])
    except (OSError, ValueError) as err:
        raise ParameterError(f'configuration refused: {err}') from None
    return config, seed, colony


def robot_param(node, n_robots: int) -> int:
    """Declare ``robot``, the node's robot's index in the colony (/cr1 is 0; default: its
    namespace's).
    """
    ns = node.get_namespace().lstrip('/')
    return int_param(node, 'robot', int(ns[2:]) - 1 if ns[:2] == 'cr' and ns[2:].isdigit()
                     else 0, 0, n_robots - 1,
                     "this robot's index in the colony (/cr1 is 0; default: its namespace's)")


def vision_parameters(config) -> dict:
    """A colony robot's vision node's parameters under ``config`` (``mode:=colony``, the
    camera's size constant ``a0``, the pack's ``pack_a0`` and the field of view ``fov``).
    ValueError unless the colony's packs are seen as a camera sees them
    (``colony.pack_bearing: blob``, cr_sim.colony).
    """
    if config['colony.pack_bearing'] != 'blob':
        raise ValueError("a colony graph's robots see through their cameras: "
                         "colony.pack_bearing must be 'blob', got "
                         f"{config['colony.pack_bearing']!r}")
    camera = config.task().camera.record()
    cp = colony_world.params(config, camera)
    return {'mode': 'colony', 'a0': float(camera['a0']), 'pack_a0': float(cp['battery_a0']),
            'fov': float(camera['horizontal_fov'])}
