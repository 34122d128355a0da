"""cr_common.cdr against rclpy's own serializer: every message type the graph and its tools
publish, filled with random values, gives the middleware's bytes (padding aside) and reads
back as the same message.
"""
from __future__ import annotations

import array
from importlib import import_module
import math
import random
import struct

import builtin_interfaces.msg
from cr_common.cdr import PRIMITIVES, serializer
import cr_interfaces.msg
import diagnostic_msgs.msg
import geometry_msgs.msg
import nav_msgs.msg
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
import rosgraph_msgs.msg
from rosidl_parser import definition as idl
import sensor_msgs.msg
import std_msgs.msg
import tf2_msgs.msg
import visualization_msgs.msg

#: Every package whose messages the graph, the colony and their tools publish or record.
PACKAGES = (builtin_interfaces.msg, std_msgs.msg, geometry_msgs.msg, sensor_msgs.msg,
            nav_msgs.msg, rosgraph_msgs.msg, tf2_msgs.msg, visualization_msgs.msg,
            diagnostic_msgs.msg, cr_interfaces.msg)
INTS = {'int8': 8, 'uint8': 8, 'int16': 16, 'uint16': 16, 'int32': 32, 'uint32': 32,
        'int64': 64, 'uint64': 64}


def message_types():
    types = []
    for module in PACKAGES:
        types += [getattr(module, n) for n in sorted(dir(module))
                  if n[0].isupper() and hasattr(getattr(module, n), 'SLOT_TYPES')]
    return types


def value(t, rng: random.Random, depth: int = 0):
    """A random value of rosidl type ``t`` as rclpy holds it."""
    if isinstance(t, idl.BasicType):
        name = t.typename
        if name in INTS:
            bits = INTS[name]
            low, high = (0, 2 ** bits - 1) if name[0] == 'u' else (-2 ** (bits - 1),
                                                                   2 ** (bits - 1) - 1)
            return rng.choice([low, high, rng.randint(low, high)])
        if name == 'boolean':
            return rng.random() < 0.5
        if name == 'octet':
            return bytes([rng.randrange(256)])
        if name == 'float':
            return struct.unpack('f', struct.pack('f', rng.uniform(-1e6, 1e6)))[0]
        if name == 'double':
            return rng.choice([rng.uniform(-1e9, 1e9), 0.0, -0.0, math.inf, 1e-300])
        if name == 'char':
            return rng.randrange(128)
        raise AssertionError(name)
    if isinstance(t, idl.NamespacedType):
        return message(getattr(import_module('.'.join(t.namespaces)), t.name), rng, depth + 1)
    if isinstance(t, idl.AbstractString):
        n = rng.randrange(0, (t.maximum_size if hasattr(t, 'maximum_size') else 12) + 1)
        return ''.join(rng.choice('abcxyz_/é€0') for _ in range(n))
    if isinstance(t, idl.Array):
        return [value(t.value_type, rng, depth) for _ in range(t.size)]
    if isinstance(t, idl.AbstractSequence):
        most = t.maximum_size if isinstance(t, idl.BoundedSequence) else (3 if depth else 6)
        return [value(t.value_type, rng, depth) for _ in range(rng.randrange(0, most + 1))]
    raise AssertionError(t)


def message(cls, rng: random.Random, depth: int = 0):
    msg = cls()
    for (name, _), t in zip(cls.get_fields_and_field_types().items(), cls.SLOT_TYPES):
        setattr(msg, name, value(t, rng, depth))
    return msg


def check_same(cls, msg) -> None:
    ours, theirs = serializer(cls)(msg), serialize_message(msg)
    assert len(ours) == len(theirs), (cls, len(ours), len(theirs))
    # Fast CDR leaves its padding as the buffer held it; ours is zeros, and is all that differs
    differ = [i for i, (a, b) in enumerate(zip(ours, theirs)) if a != b]
    assert all(ours[i] == 0 for i in differ), (cls, differ)
    assert deserialize_message(ours, cls) == msg
    assert serializer(cls)(deserialize_message(theirs, cls)) == ours


TYPES = message_types()


def test_every_type_has_a_generated_serializer():
    assert len(TYPES) > 100
    assert [cls for cls in TYPES if serializer(cls) is serialize_message] == []


@pytest.mark.parametrize('cls', TYPES, ids=lambda c: f'{c.__module__.split(".")[0]}/{c.__name__}')
def test_random_messages_give_the_middlewares_bytes(cls):
    rng = random.Random(cls.__name__)
    check_same(cls, cls())
    for _ in range(12):
        check_same(cls, message(cls, rng))


def test_a_camera_image_and_an_odometry_as_the_simulator_makes_them():
    Image, Odometry = sensor_msgs.msg.Image, nav_msgs.msg.Odometry
    image = Image(height=120, width=160, encoding='rgb8', step=480)
    image.data = np.random.default_rng(1).integers(0, 256, 57600, dtype=np.uint8).tobytes()
    image.header.frame_id = 'cr1/camera'
    check_same(Image, image)
    odom = Odometry(child_frame_id='cr1/base_link')
    odom.pose.covariance = np.linspace(0, 1, 36)
    odom.pose.pose.position.x = math.nan          # a NaN keeps its bits
    ours = serializer(Odometry)(odom)
    assert ours == serializer(Odometry)(deserialize_message(serialize_message(odom), Odometry))


def test_values_that_do_not_fit_are_refused_as_rclpy_refuses_them():
    Header, UInt8MultiArray = std_msgs.msg.Header, std_msgs.msg.UInt8MultiArray
    header = Header()
    object.__setattr__(header.stamp, '_sec', 2 ** 40)     # past rclpy's own setter check
    with pytest.raises(struct.error):
        serializer(Header)(header)
    msg = UInt8MultiArray()
    msg.data = array.array('B', [1, 2, 3])
    assert serializer(UInt8MultiArray)(msg) == serializer(UInt8MultiArray)(
        deserialize_message(serialize_message(msg), UInt8MultiArray))


def test_the_primitives_are_those_of_rosidl():
    assert set(PRIMITIVES) <= set(idl.BASIC_TYPES)
