"""What RViz and Foxglove's 3D panel draw of a colony: ``/colony/markers``.

One visualization_msgs/MarkerArray in ``map`` (REP-105; the arena's corner at the origin):
the arena's walls; each robot's body, coloured by its battery (green full, red empty; grey and
faint when no agent lives in it), its heading and a label (its namespace, agent id and
energy); each battery pack (blue); and a line between the two partners of every mating of the
last ``MATING_SHOWN_STEPS`` steps (magenta), so that who mated with whom stays visible for a
few seconds of the colony's time.
"""
from __future__ import annotations

from collections import deque

from cr_common.diff_drive import yaw_quaternion
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

#: Steps a mating's line stays (25 steps: 5 s of the colony's time).
MATING_SHOWN_STEPS = 25
BATTERY_COLOUR = ColorRGBA(r=0.1, g=0.3, b=0.95, a=1.0)
MATING_COLOUR = ColorRGBA(r=0.9, g=0.1, b=0.8, a=1.0)
GREY = ColorRGBA(r=0.6, g=0.6, b=0.6, a=1.0)


def energy_colour(energy: float, alive: bool) -> ColorRGBA:
    """Green at a full battery through yellow to red at an empty one; faint grey when dead."""
    if not alive:
        return ColorRGBA(r=0.5, g=0.5, b=0.5, a=0.3)
    e = min(1.0, max(0.0, float(energy)))
    return ColorRGBA(r=min(1.0, 2.0 * (1.0 - e)), g=min(1.0, 2.0 * e), b=0.1, a=1.0)


class MatingLog:
    """The matings of the last ``MATING_SHOWN_STEPS`` steps: (step, robot i, robot j)."""

    def __init__(self):
        self.recent: deque = deque()

    def add(self, step: int, i: int, j: int) -> None:
        self.recent.append((int(step), int(i), int(j)))

    def shown(self, step: int) -> list[tuple[int, int, int]]:
        while self.recent and self.recent[0][0] <= step - MATING_SHOWN_STEPS:
            self.recent.popleft()
        return list(self.recent)


def colony_markers(stamp, arena: float, body_radius: float, body_height: float,
                   battery_radius: float, battery_height: float, robots, poses, alive, energy,
                   agents, batteries, matings) -> MarkerArray:
    """The colony's markers (module doc), sizes in m. ``robots``: the namespaces;
    ``poses`` (N, 3), ``alive``, ``energy``, ``agents`` per robot; ``batteries`` (B, 2);
    ``matings``: the (step, i, j) to draw.
    """
    header = Header(stamp=stamp, frame_id='map')

    def marker(ns: str, i: int, kind: int, colour: ColorRGBA) -> Marker:
        m = Marker(header=header, ns=ns, id=i, type=kind, color=colour)
        m.pose.orientation.w = 1.0
        return m

    walls = marker('arena', 0, Marker.LINE_STRIP, GREY)
    walls.points = [Point(x=float(x), y=float(y)) for x, y in
                    ((0, 0), (arena, 0), (arena, arena), (0, arena), (0, 0))]
    walls.scale.x = 0.02
    out = [walls]
    for i, (ns, pose) in enumerate(zip(robots, poses)):
        x, y, yaw = (float(v) for v in pose)
        _, _, qz, qw = yaw_quaternion(yaw)
        body = marker('robots', i, Marker.CYLINDER, energy_colour(energy[i], alive[i]))
        body.pose.position.x, body.pose.position.y = x, y
        body.pose.position.z = 0.5 * body_height
        body.scale.x = body.scale.y = 2.0 * body_radius
        body.scale.z = body_height
        heading = marker('headings', i, Marker.ARROW, ColorRGBA(r=0.9, g=0.1, b=0.1, a=1.0))
        heading.pose.position.x, heading.pose.position.y = x, y
        heading.pose.position.z = body_height
        heading.pose.orientation.z, heading.pose.orientation.w = qz, qw
        heading.scale.x, heading.scale.y, heading.scale.z = 1.5 * body_radius, 0.02, 0.02
        label = marker('labels', i, Marker.TEXT_VIEW_FACING, ColorRGBA(r=1.0, g=1.0, b=1.0,
                                                                       a=1.0))
        label.pose.position.x, label.pose.position.y = x, y
        label.pose.position.z = 2.5 * body_height
        label.scale.z = 0.08
        label.text = (f'{ns.strip("/")} a{int(agents[i])} {100.0 * float(energy[i]):.0f}%'
                      if alive[i] else f'{ns.strip("/")} (no agent)')
        out += [body, heading, label]
    for b, (x, y) in enumerate(batteries):
        pack = marker('batteries', b, Marker.CYLINDER, BATTERY_COLOUR)
        pack.pose.position.x, pack.pose.position.y = float(x), float(y)
        pack.pose.position.z = 0.5 * battery_height
        pack.scale.x = pack.scale.y = 2.0 * battery_radius
        pack.scale.z = battery_height
        out.append(pack)
    lines = marker('matings', 0, Marker.LINE_LIST, MATING_COLOUR)
    lines.scale.x = 0.03
    for _, i, j in matings:
        for r in (i, j):
            lines.points.append(Point(x=float(poses[r][0]), y=float(poses[r][1]),
                                      z=body_height))
    if not lines.points:           # an empty LINE_LIST is drawn as nothing: delete it
        lines.action = Marker.DELETE
    out.append(lines)
    return MarkerArray(markers=out)
