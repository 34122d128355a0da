"""The colony's markers (cr_colony.markers): what RViz and Foxglove draw of N robots, their
batteries, the packs, and who mated with whom.
"""
from cr_colony.markers import colony_markers, energy_colour, MATING_SHOWN_STEPS, MatingLog
import numpy as np
from visualization_msgs.msg import Marker


def markers(matings):
    poses = np.array([[0.5, 0.5, 0.0], [1.0, 0.5, 3.1], [1.5, 1.5, 1.0]])
    return colony_markers(None, 2.0, 0.055, 0.1, 0.04, 0.05, ['/cr1', '/cr2', '/cr3'], poses,
                          [1, 1, 0], [1.0, 0.25, 0.0], [7, 8, 2], np.array([[0.2, 1.8]]),
                          matings).markers


def test_every_robot_pack_and_recent_mating_is_drawn_in_map():
    out = markers([(10, 0, 1)])
    by_ns = {}
    for m in out:
        by_ns.setdefault(m.ns, []).append(m)
        assert m.header.frame_id == 'map'
    assert {k: len(v) for k, v in by_ns.items()} == {
        'arena': 1, 'robots': 3, 'headings': 3, 'labels': 3, 'batteries': 1, 'matings': 1}
    assert [m.text for m in by_ns['labels']] == ['cr1 a7 100%', 'cr2 a8 25%', 'cr3 (no agent)']
    full, low, dead = (m.color for m in by_ns['robots'])
    assert full.g > full.r and low.r > low.g and dead.a < 0.5
    (line,) = by_ns['matings']
    assert line.type == Marker.LINE_LIST and line.action == Marker.ADD
    assert [(p.x, p.y) for p in line.points] == [(0.5, 0.5), (1.0, 0.5)]
    (none,) = [m for m in markers([]) if m.ns == 'matings']
    assert none.action == Marker.DELETE


def test_a_mating_stays_drawn_for_its_steps_then_goes():
    log = MatingLog()
    log.add(100, 0, 1)
    log.add(110, 2, 3)
    assert log.shown(100 + MATING_SHOWN_STEPS - 1) == [(100, 0, 1), (110, 2, 3)]
    assert log.shown(100 + MATING_SHOWN_STEPS) == [(110, 2, 3)]
    assert energy_colour(0.5, True).a == 1.0
