"""A message's CDR bytes, as the middleware's serializer makes them, in a few microseconds.

``rclpy.serialization.serialize_message`` converts a Python message to its C struct and then
serializes that with Fast CDR: 7 us for a Clock, 13-23 us for a CameraInfo or an Odometry,
31 us for a camera image. The in-process recorder of the composed mode (cr_common.intra hands
it the messages the nodes publish) serialized 20 messages a step that way. :func:`serializer`
gives, per message type, a Python function generated from the type's own description
(``SLOT_TYPES``, rosidl's definition of each field) that writes the same bytes straight from
the Python object, as rosidl's own generated code does in C:

* the encapsulation header of little-endian plain CDR (``00 01 00 00``), then the fields in
  order, each primitive aligned to its size (at most 8) counted from the end of the header;
  consecutive fixed-size fields are packed by one ``struct`` call with their padding;
* a string is its length (with the NUL) as uint32, its UTF-8 bytes and a NUL; a sequence its
  count as uint32 and its elements; a fixed array its elements only; a nested message inline;
  a message without fields one zero byte (rosidl's ``structure_needs_at_least_one_member``);
* numeric sequences (``array.array``) and fixed arrays (numpy) are copied as one buffer;
* the bytes are as many as the middleware's estimate of the message's size: a type of fixed
  size (no string, no sequence in it) its size rounded up to 4 (for RTPS); any other type as
  long as its fields, but the estimate counts the padding before the first element of an
  empty sequence of 8-byte numbers, which Fast CDR does not write: such a message ends with
  that many more zeros.

Padding bytes are zeros (Fast CDR leaves whatever the buffer held); every other byte is the
middleware's, which ``test_cdr.py`` checks type by type against ``serialize_message``. A value
that does not fit its field (an integer out of range, a string where a number must be) raises
``struct.error``, ``TypeError`` or ``ValueError``, as rclpy's conversion does. Types with
fields this module does not write (wide strings, ``char``, ``long double``) have no
generated function: :func:`serializer` returns ``rclpy.serialization.serialize_message``.

    from cr_common.cdr import serializer
    data = serializer(Odometry)(msg)     # == serialize_message(msg) but for padding bytes
"""
from __future__ import annotations

import functools
from importlib import import_module
import struct
from typing import Callable

from rclpy.serialization import serialize_message
from rosidl_parser import definition as idl

#: struct codes and sizes of the primitive types (rosidl names).
PRIMITIVES = {
    'boolean': '?', 'octet': 'c', 'float': 'f', 'double': 'd', 'int8': 'b', 'uint8': 'B',
    'int16': 'h', 'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
}
HEADER = b'\x00\x01\x00\x00'        # CDR_LE, no options
_ZEROS = tuple(bytes(n) for n in range(8))


class Unsupported(Exception):
    """A field :func:`serializer` has no code for (module doc)."""


def _type_class(t: idl.NamespacedType):
    return getattr(import_module('.'.join(t.namespaces)), t.name)


def _fields(cls) -> list[tuple[str, object]]:
    return list(zip(cls.get_fields_and_field_types(), cls.SLOT_TYPES))


class _Writer:
    """Source of one type's serializer: the lines that append each field to ``b``.

    The offset (from the end of the header) is known modulo ``modulus`` as ``rest`` while
    writing: an alignment that divides the modulus is a fixed count of padding bytes, known
    when the code is written; a larger one is computed from ``len(b)`` when it runs.
    """

    def __init__(self, constants: dict, estimate: bool):
        self.estimate = estimate    # the middleware's size estimate: pads even empty sequences
        self.short = False          # may skip a pad the estimate counts (module doc)
        self.lines: list[str] = []
        self.constants = constants
        self.rest, self.modulus = 0, 8
        self.format, self.values = '', []
        self.temporaries = 0
        self.fixed = True           # no string or sequence so far: a plain type

    # -- what the code knows of the offset ------------------------------------------------
    def align(self, size: int) -> None:
        size = min(size, 8)
        if size <= 1:
            return
        if size <= self.modulus:
            pad = -self.rest % size
            if pad:
                self.format += 'x' * pad
                self.advance(pad)
        else:
            self.flush()
            self.lines.append(f'b += _ZEROS[(4 - len(b)) % {size}]')
            self.rest, self.modulus = 0, size

    def advance(self, count: int) -> None:
        self.rest = (self.rest + count) % self.modulus

    def unknown(self, rest_modulus: int = 1) -> None:
        """After bytes of a length known only when the code runs: the offset is known
        modulo ``rest_modulus`` (as 0) at most.
        """
        self.rest, self.modulus = 0, max(1, min(rest_modulus, self.modulus, 8))

    # -- code ---------------------------------------------------------------------------------
    def constant(self, value) -> str:
        name = f'_c{len(self.constants)}'
        self.constants[name] = value
        return name

    def temporary(self) -> str:
        self.temporaries += 1
        return f'_t{self.temporaries}'

    def primitive(self, code: str, expr: str) -> None:
        size = struct.calcsize(code)
        self.align(size)
        self.format += code
        self.values.append(expr)
        self.advance(size)

    def flush(self) -> None:
        if self.format:
            pack = self.constant(struct.Struct('<' + self.format).pack)
            self.lines.append(f'b += {pack}({", ".join(self.values)})')
            self.format, self.values = '', []

    def raw(self, line: str) -> None:
        self.flush()
        self.lines.append(line)

    # -- fields -------------------------------------------------------------------------------
    def message(self, cls, expr: str) -> None:
        fields = _fields(cls)
        if not fields:
            self.primitive('B', '0')
        for name, t in fields:
            self.field(t, f'{expr}.{name}')

    def field(self, t, expr: str) -> None:
        if isinstance(t, (idl.UnboundedString, idl.BoundedString, idl.UnboundedSequence,
                          idl.BoundedSequence)):
            self.fixed = False
        if isinstance(t, idl.BasicType):
            if t.typename not in PRIMITIVES:
                raise Unsupported(t.typename)
            self.primitive(PRIMITIVES[t.typename], expr)
        elif isinstance(t, idl.NamespacedType):
            self.message(_type_class(t), expr)
        elif isinstance(t, (idl.UnboundedString, idl.BoundedString)):
            s = self.temporary()
            self.raw(f'{s} = {expr}.encode()')
            self.primitive('I', f'len({s}) + 1')
            self.raw(f'b += {s}')
            self.raw("b += b'\\x00'")
            self.unknown()
        elif isinstance(t, idl.Array):
            self.array(t.value_type, expr, t.size)
        elif isinstance(t, (idl.UnboundedSequence, idl.BoundedSequence)):
            self.array(t.value_type, expr, None)
        else:
            raise Unsupported(type(t).__name__)

    def array(self, t, expr: str, size) -> None:
        """Write the elements of type ``t``: a fixed array of ``size``, or a sequence."""
        v = self.temporary()
        self.raw(f'{v} = {expr}')
        if size is None:
            self.primitive('I', f'len({v})')
        elif size == 0:
            return
        if isinstance(t, idl.BasicType) and t.typename in PRIMITIVES and \
                t.typename not in ('boolean', 'octet'):
            code = PRIMITIVES[t.typename]
            width = struct.calcsize(code)
            if size is None:
                if width > 4:
                    # after the count, 8-byte elements are aligned only if there are any
                    # (Fast CDR aligns as it writes the first)
                    self.flush()
                    pad = f'{-self.rest % 8}' if self.modulus == 8 else '(4 - len(b)) % 8'
                    if pad != '0' and self.estimate:
                        self.lines.append(f'b += _ZEROS[{pad}]')
                    elif pad != '0':
                        self.lines.append(f'if {v}: b += _ZEROS[{pad}]')
                        self.lines.append('else: _short = True')
                        self.short = True
                # array.array (rclpy's numeric sequences) is one buffer of the element type
                self.raw(f'b += {v} if {v}.__class__ is _array and {v}.typecode == '
                         f'{code!r} else _pack_all({code!r}, {v})')
                self.unknown(min(width, 4))
                return
            # numpy (rclpy's fixed numeric arrays): its buffer when of the field's dtype
            self.align(width)
            self.raw(f'b += {v}.tobytes() if {v}.__class__ is _ndarray and '
                     f'{v}.dtype.char == {code!r} and {v}.shape == ({size},) else '
                     f'_as_dtype({v}, {code!r}, {size})')
            self.advance(width * size)
            return
        if isinstance(t, idl.BasicType) and t.typename in ('boolean', 'octet'):
            self.raw(f'b += _pack_all({PRIMITIVES[t.typename]!r}, {v})')
            self.unknown() if size is None else self.advance(size)
            return
        # strings and messages: element by element, each with its own serializer
        if isinstance(t, idl.NamespacedType):
            write = _element_writer(_type_class(t), self.estimate)
            self.fixed = self.fixed and write.fixed
            element = self.constant(write)
            if write.short:
                self.raw(f'for _x in {v}: _short |= {element}(_x, b)')
                self.short = True
            else:
                self.raw(f'for _x in {v}: {element}(_x, b)')
        elif isinstance(t, (idl.UnboundedString, idl.BoundedString)):
            self.raw(f'for _x in {v}: _string(_x, b)')
        else:
            raise Unsupported(type(t).__name__)
        self.unknown()


def _pack_all(code: str, values) -> bytes:
    return struct.pack(f'<{len(values)}{code}', *values)


def _as_dtype(values, code: str, size: int) -> bytes:
    import numpy as np
    a = np.asarray(values, dtype=np.dtype('<' + code))
    if a.shape != (size,):
        raise ValueError(f'{a.shape[0] if a.ndim == 1 else a.shape} values for an array of '
                         f'{size}')
    return a.tobytes()


def _string(s: str, b: bytearray) -> None:
    data = s.encode()
    b += _ZEROS[(4 - len(b)) % 4]
    b += struct.pack('<I', len(data) + 1)
    b += data
    b += b'\x00'


def _namespace(constants: dict) -> dict:
    from array import array
    import numpy as np
    return {'_HEADER': HEADER, '_ZEROS': _ZEROS, '_array': array, '_ndarray': np.ndarray,
            '_pack_all': _pack_all, '_as_dtype': _as_dtype, '_string': _string, **constants}


def _compile(cls, element: bool, estimate: bool):
    """The writer of ``cls``: ``write(m) -> bytes`` (the message), or ``write(m, b) -> short``
    (``element``: appends ``m`` to ``b`` where ``b`` ends, as a sequence's element does).
    """
    writer = _Writer({}, estimate)
    if element:
        writer.unknown()         # written where the element before it ended
    writer.message(cls, 'm')
    writer.flush()
    lines = writer.lines
    if writer.short:
        lines = ['_short = False'] + lines
    if element:
        source = 'def write(m, b):\n' + ''.join(f'    {line}\n' for line in lines)
        source += '    return _short\n' if writer.short else ''
    else:
        tail = ['b += _ZEROS[-len(b) % 4]'] if writer.fixed else []
        if writer.short:
            # as long as the middleware's estimate of its size (module doc)
            writer.constants['_estimate'] = _generated(cls, estimate=True)
            tail += ['if _short: b += bytes(len(_estimate(m)) - len(b))']
        source = 'def write(m):\n    b = bytearray(_HEADER)\n' + ''.join(
            f'    {line}\n' for line in lines + tail + ['return bytes(b)'])
    namespace = _namespace(writer.constants)
    exec(compile(source, f'<cdr {cls.__module__}.{cls.__name__}>', 'exec'), namespace)
    write = namespace['write']
    write.source, write.fixed, write.short = source, writer.fixed, writer.short
    return write


@functools.lru_cache(maxsize=None)
def _element_writer(cls, estimate: bool):
    return _compile(cls, True, estimate)


@functools.lru_cache(maxsize=None)
def _generated(cls, estimate: bool = False):
    """The generated writer of ``cls`` (``estimate``: of the middleware's size estimate)."""
    return _compile(cls, False, estimate)


@functools.lru_cache(maxsize=None)
def serializer(cls) -> Callable[[object], bytes]:
    """The function that gives a message of type ``cls`` as its CDR bytes (module doc)."""
    try:
        return _generated(cls)
    except Unsupported:
        return serialize_message
