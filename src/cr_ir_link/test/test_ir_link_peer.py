"""The ir_link node of a colony's robot (``role:=peer``, cr_ir_link.peer) over DDS: three
installed executables in /cr1, /cr2 and /cr3, the test as the IR channel. A REQUEST goes to
every robot; the channel lets only the robot it points at hear it (here /cr3's reaches /cr1),
and the answers go to the robot they are addressed to.
"""
import json

from builtin_interfaces.msg import Time
from cr_common.processes import ProcessGroup
from cr_interfaces.msg import IrFrame
from ir_channel import assert_clean_exit, Channel, KEY, STAMP, start_link
import pytest

pytestmark = pytest.mark.ros

NAMESPACES = ('/cr1', '/cr2', '/cr3')
#: who hears a robot's REQUEST (the world's IR geometry, here fixed)
HEARS = {'/cr3': ['/cr1'], '/cr1': ['/cr2'], '/cr2': []}
REFRACTORY_S = 30.0


def route(source, msg, namespaces):
    if msg.to_id == 0:
        return HEARS[source]
    return [ns for ns in namespaces if ns == f'/cr{msg.to_id}']


def start_colony(group, tmp_path):
    config = {f'{ns}/ir_link': {'ros__parameters': {
        'robot_id': int(ns[-1]), 'role': 'peer', 'colony': [1, 2, 3], 'timeout': 2.0,
        'refractory': REFRACTORY_S, 'payload': json.dumps({'robot': int(ns[-1])}),
        'auth_key': KEY.hex()}} for ns in NAMESPACES}
    path = tmp_path / 'ir_link.yaml'
    path.write_text(json.dumps(config))  # JSON is YAML
    for ns in NAMESPACES:
        start_link(group, ns, path)


def test_the_robot_that_hears_a_request_mates_and_then_neither_mates_again_soon(tmp_path, ros):
    add, spin_until = ros
    with ProcessGroup(tmp_path) as group:
        start_colony(group, tmp_path)
        channel = add(Channel(namespaces=NAMESPACES, route=route))
        channel.handshake(spin_until)
        channel.attempt(ns='/cr3')
        spin_until(lambda: channel.results['/cr3'] and channel.results['/cr1'], 10.0,
                   'both mating results')
        (three,), (one,) = channel.results['/cr3'], channel.results['/cr1']
        assert (three.success, three.partner_id) == (True, 1), three
        assert (one.success, one.partner_id) == (True, 3), one
        assert json.loads(bytes(three.partner_payload)) == {'robot': 1}
        assert json.loads(bytes(one.partner_payload)) == {'robot': 3}
        kinds = {ns: [(f.kind, f.to_id) for f in channel.frames[ns]] for ns in NAMESPACES}
        assert kinds == {'/cr3': [(IrFrame.REQUEST, 0), (IrFrame.CONFIRM, 1)],
                         '/cr1': [(IrFrame.ACKNOWLEDGE, 3)], '/cr2': []}
        # within the refractory time: /cr1 attempts (heard by /cr2) and nothing is sent
        channel.attempt(stamp=Time(sec=STAMP.sec + 1), ns='/cr1')
        spin_until(lambda: channel.counters('/cr1/ir_link').get('attempts_refractory') == 1,
                   10.0, "/cr1's refractory attempt on /diagnostics")
        assert len(channel.frames['/cr1']) == 1 and channel.results['/cr2'] == []
        spin_until(lambda: all(channel.counters(f'{ns}/ir_link').get('matings') == 1
                               for ns in ('/cr1', '/cr3')), 10.0, 'the matings on /diagnostics')
        assert channel.counters('/cr2/ir_link')['matings'] == 0
        assert 'peer 3 <-> colony [1, 2], refractory 30.0 s' in group.log_text('/cr3')
        assert_clean_exit(group)
