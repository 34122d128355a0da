"""The parameters every node of a colony's graph shares: its configuration, seed and colony."""
from __future__ import annotations

from cr_common.node import int_param, param, ParameterError
from cr_evolution.config import load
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
