"""
The exact length of a serialized (CDR) ROS message, walked along its .msg fields.

``rclpy.serialization.serialize_message`` returns the RMW's size estimate,
which after an empty sequence runs past the message; the recorder cuts each
message where cdr_length says it ends (see cdr_length).
"""

import struct

from .msg_definitions import DefinitionNotFoundError, fields, full_type_name, PRIMITIVE_SIZES


# Ops of a CDR length plan (see cdr_length).
_PRIM, _STRING, _SEQ_PRIM, _SEQ_STRING, _SEQ_STRUCT, _ARR_STRING, _ARR_STRUCT = range(7)
_U32 = struct.Struct('<I').unpack_from


def _plan(type_name, depth=0):
    if depth > 50:
        raise ValueError(f'{type_name}: nested too deep')
    plan = []
    for base, count in fields(type_name):
        size = PRIMITIVE_SIZES.get(base)
        if base == 'wstring':
            raise ValueError(f'{type_name}: wstring is not measured')
        if size is not None:
            if count is None:
                plan.append((_PRIM, size, 1))
            elif count < 0:
                plan.append((_SEQ_PRIM, size, 0))
            elif count:
                plan.append((_PRIM, size, count))
        elif base == 'string':
            plan.append((_STRING, 0, 0) if count is None else
                        (_SEQ_STRING, 0, 0) if count < 0 else (_ARR_STRING, 0, count))
        else:
            inner = _plan(base, depth + 1)
            if count is None:
                plan.extend(inner)        # a nested struct is its fields, in place
            elif count < 0:
                plan.append((_SEQ_STRUCT, inner, 0))
            elif count:
                plan.append((_ARR_STRUCT, inner, count))
    merged = []                           # int32 sec, uint32 nanosec -> one op
    for op in plan:
        if merged and op[0] == _PRIM and merged[-1][0] == _PRIM and merged[-1][1] == op[1]:
            merged[-1] = (_PRIM, op[1], merged[-1][2] + op[2])
        else:
            merged.append(op)
    return tuple(merged)


def _count(data, pos):
    """Return (the uint32 length or count at body offset ``pos``, aligned; the offset after it)."""
    pos = (pos + 3) & ~3
    return _U32(data, 4 + pos)[0], pos + 4


def _walk(plan, data, pos):
    """Return the end of one serialized value of ``plan`` at body offset ``pos``."""
    for op, arg, count in plan:
        if op == _PRIM:
            pos = ((pos + arg - 1) // arg) * arg + arg * count
        elif op == _STRING or op == _ARR_STRING:
            for _ in range(count or 1):
                length, pos = _count(data, pos)
                pos += length
        elif op == _SEQ_PRIM:
            n, pos = _count(data, pos)
            if n:
                pos = ((pos + arg - 1) // arg) * arg + arg * n
        elif op == _SEQ_STRING:
            n, pos = _count(data, pos)
            for _ in range(n):
                length, pos = _count(data, pos)
                pos += length
        elif op == _SEQ_STRUCT:
            n, pos = _count(data, pos)
            for _ in range(n):
                pos = _walk(arg, data, pos)
        else:                             # _ARR_STRUCT
            for _ in range(count):
                pos = _walk(arg, data, pos)
    return pos


def cdr_length(type_name):
    """
    Return a function giving the exact length of a little-endian CDR message of a type.

    ``rclpy.serialization.serialize_message`` returns the RMW's *estimated*
    size: after an empty sequence (a JointState without efforts, every
    ParameterEvent) the buffer runs on with up to 16 bytes of uninitialised
    memory, which DDS never sends and rosbag2 never records, and which strict
    readers refuse (rosbags: "CDR message size mismatch"). The function walks
    the serialized bytes along the type's ``.msg`` fields (sequence lengths,
    string lengths, CDR alignment) and returns where the message ends, or
    ``len(data)`` when it cannot tell (big-endian data, a short buffer).
    Returns None for a type it does not measure (``wstring`` fields).
    """
    try:
        plan = _plan(full_type_name(type_name))
    except (DefinitionNotFoundError, ValueError):
        return None

    def length(data):
        if len(data) < 4 or data[1] != 1:
            return len(data)
        try:
            end = 4 + _walk(plan, data, 0)
        except struct.error:
            return len(data)
        return end if end <= len(data) else len(data)

    return length
