"""cr_common.intra: a composed process's own subscriptions get each message once, directly, and
readers in other participants still get every message through the middleware.
"""
import math
import threading

from cr_common import intra
from cr_common.node import GraphNode, LATCHED, make_executor, spin_once, STEP_QUEUE, \
    subscribe_with_info
import pytest
import rclpy
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64, Int32, String

#: spins of an executor a wait may take: a bound on the work, not on the wall's time
SPINS = 20000


@pytest.fixture
def process(monkeypatch):
    """Intra-process delivery on, in a context of its own, and a second context: another
    participant, as a process outside the composed one is.
    """
    monkeypatch.setattr(intra, '_PROCESS', None)
    inside, outside = rclpy.Context(), rclpy.Context()
    delivery = intra.enable(inside)
    for context in (inside, outside):
        rclpy.init(context=context, args=['--ros-args', '-p', 'use_sim_time:=false'])
    nodes = []

    def node(name, context=inside):
        n = GraphNode(name, context=context)
        nodes.append(n)
        return n
    yield delivery, inside, outside, node
    for n in nodes:
        n.destroy_node()
    for context in (inside, outside):
        rclpy.try_shutdown(context=context)


def spin_until(executors, done):
    for _ in range(SPINS):
        if done():
            return
        for executor in executors:
            spin_once(executor, 0.01)
    raise AssertionError('not done within the spins')


def test_local_subscriptions_get_each_message_directly_and_nothing_goes_to_the_middleware(
        process):
    delivery, inside, _, node = process
    a, b = node('a'), node('b')
    got, raw, info = [], [], []
    pub = a.create_publisher(String, '/t', STEP_QUEUE)
    b.create_subscription(String, '/t', got.append, STEP_QUEUE)
    b.create_subscription(String, '/t', raw.append, STEP_QUEUE, raw=True)
    subscribe_with_info(b, String, '/t', lambda m, i: info.append(i), STEP_QUEUE)
    executor = make_executor(inside, nodes=[a, b])
    executor.add_node(a)
    executor.add_node(b)
    spin_until([executor], lambda: pub.get_subscription_count() == 3)
    sent = [String(data=f'm{k}') for k in range(50)]
    for msg in sent:
        pub.publish(msg)
    assert got == [] and delivery.queue          # never from within publish
    spin_until([executor], lambda: len(got) == 50)
    for _ in range(50):
        spin_once(executor, 0.01)
    assert got == sent and all(x is y for x, y in zip(got, sent))     # shared, in order
    assert raw == [serialize_message(m) for m in sent]
    assert [i['reception_sequence_number'] for i in info] == list(range(1, 51))
    assert all(i['received_timestamp'] >= i['source_timestamp'] > 0 for i in info)
    assert delivery.published == 0                # no reader outside: no middleware traffic
    executor.shutdown()


def test_outside_readers_get_every_message_and_local_ones_do_not_get_it_twice(process):
    delivery, inside, outside, node = process
    a, b, o = node('a'), node('b'), node('observer', outside)
    local, far = [], []
    pub = a.create_publisher(Int32, '/n', STEP_QUEUE)
    sub = b.create_subscription(Int32, '/n', local.append, STEP_QUEUE)
    o.create_subscription(Int32, '/n', far.append, STEP_QUEUE)
    nans, far_nans = [], []
    nan_pub = a.create_publisher(Float64, '/nan', STEP_QUEUE)
    nan_sub = subscribe_with_info(b, Float64, '/nan', lambda m, i: nans.append(m), STEP_QUEUE)
    o.create_subscription(Float64, '/nan', far_nans.append, STEP_QUEUE)
    ex_in, ex_out = make_executor(inside, nodes=[a, b]), make_executor(outside, nodes=[o])
    ex_in.add_node(a)
    ex_in.add_node(b)
    ex_out.add_node(o)
    spin_until([ex_in, ex_out], lambda: pub.get_subscription_count() == 2
               and nan_pub.get_subscription_count() == 2)
    for k in range(200):
        pub.publish(Int32(data=k))
        nan_pub.publish(Float64(data=math.nan))      # not equal to itself: told by its info
    # every copy of the middleware back at the local subscription, and dropped there
    spin_until([ex_in, ex_out], lambda: len(far) == len(far_nans) == 200
               and not sub.local.expected and not nan_sub.local.expected)
    for _ in range(100):
        spin_once(ex_in, 0.01)
    assert [m.data for m in local] == list(range(200))
    assert [m.data for m in far] == list(range(200))
    assert len(nans) == 200 and all(math.isnan(m.data) for m in nans)
    assert delivery.published == 400
    # a publisher outside reaches the local subscription through the middleware
    other = o.create_publisher(Int32, '/n', STEP_QUEUE)
    spin_until([ex_in, ex_out], lambda: other.get_subscription_count() == 2)
    other.publish(Int32(data=-1))
    spin_until([ex_in, ex_out], lambda: len(local) == 201)
    assert local[-1].data == -1
    ex_in.shutdown()
    ex_out.shutdown()


def test_latched_topics_other_threads_and_qos_stay_with_the_middleware(process):
    delivery, inside, _, node = process
    a, b = node('a'), node('b')
    latched, volatile, best_effort = [], [], []
    pub_latched = a.create_publisher(String, '/latched', LATCHED)
    pub = a.create_publisher(String, '/v', STEP_QUEUE)
    pub_be = a.create_publisher(String, '/be', QoSProfile(
        depth=10, reliability=QoSReliabilityPolicy.BEST_EFFORT))
    b.create_subscription(String, '/latched', latched.append, LATCHED)
    sub = b.create_subscription(String, '/v', volatile.append, STEP_QUEUE)
    b.create_subscription(String, '/be', best_effort.append, STEP_QUEUE)   # reliable reader
    executor = make_executor(inside, nodes=[a, b])
    executor.add_node(a)
    executor.add_node(b)
    spin_until([executor], lambda: pub_latched.get_subscription_count() == 1
               and pub.get_subscription_count() == 1)
    pub_latched.publish(String(data='books'))
    assert sub.local is not None and not delivery.queue       # latched: not local
    thread = threading.Thread(target=lambda: pub.publish(String(data='from a thread')))
    thread.start()
    thread.join()
    assert not delivery.queue                               # another thread: the middleware
    pub_be.publish(String(data='best effort'))              # a reliable reader: no match
    spin_until([executor], lambda: latched and volatile)
    for _ in range(100):
        spin_once(executor, 0.01)
    assert [m.data for m in latched] == ['books']
    assert [m.data for m in volatile] == ['from a thread']
    assert best_effort == []
    executor.shutdown()


def test_a_slow_subscription_keeps_its_depths_newest_messages(process):
    delivery, inside, _, node = process
    a, b = node('a'), node('b')
    got, every = [], []
    pub = a.create_publisher(Int32, '/n', STEP_QUEUE)
    sub = b.create_subscription(Int32, '/n', got.append, 3)
    b.create_subscription(Int32, '/n', every.append,
                          QoSProfile(depth=3, history=QoSHistoryPolicy.KEEP_ALL))
    for k in range(10):
        pub.publish(Int32(data=k))
    assert intra.drain() == 3 + 10
    assert [m.data for m in got] == [7, 8, 9] and sub.local.dropped == 7
    assert [m.data for m in every] == list(range(10))          # keep-all keeps every one
    b.destroy_subscription(sub)
    pub.publish(Int32(data=10))
    assert intra.drain() == 1 and not delivery.queue      # only the one left
    assert [m.data for m in got] == [7, 8, 9] and every[-1].data == 10


def test_an_observers_deliveries_wait_behind_the_graphs_and_none_is_lost(process):
    """A background subscription (the recorder's) gets every message, in its order, after the
    chain of callbacks that published them; at most LATER_KEPT of them wait.
    """
    delivery, inside, _, node = process
    a, b, recorder = node('a'), node('b'), node('recorder')
    order, recorded, waiting = [], [], []
    ping = a.create_publisher(Int32, '/ping', STEP_QUEUE)
    pong = b.create_publisher(Int32, '/pong', STEP_QUEUE)

    def on_ping(msg):               # a chain: each ping is answered, up to 200
        order.append(('ping', msg.data))
        pong.publish(Int32(data=msg.data))

    def on_pong(msg):
        order.append(('pong', msg.data))
        if msg.data < 199:
            ping.publish(Int32(data=msg.data + 1))

    b.create_subscription(Int32, '/ping', on_ping, STEP_QUEUE)
    a.create_subscription(Int32, '/pong', on_pong, STEP_QUEUE)
    for topic in ('/ping', '/pong'):
        subscribe_with_info(recorder, Int32, topic, lambda m, i, t=topic: (
            recorded.append((t[1:], m)), waiting.append(len(delivery.later)),
            order.append(('recorded', t))), 1000, raw=True, background=True)
    ping.publish(Int32(data=0))
    assert order == []                               # a publish calls no callback
    assert intra.drain() == 800
    chain = [(name, k) for k in range(200) for name in ('ping', 'pong')]
    assert [entry for entry in order if entry[0] != 'recorded'] == chain
    first = intra.LATER_KEPT - 1                     # the chain goes first: then 64 wait
    assert order[:first] == chain[:first] and order[first][0] == 'recorded'
    assert recorded == [(name, serialize_message(Int32(data=k))) for name, k in chain]
    assert max(waiting) < intra.LATER_KEPT and not delivery.later   # bounded, drained
