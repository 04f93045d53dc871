"""
Our messages in CDR without rclpy: fixed layouts, filled one at a time or in bulk.

The node publishes and records the same few layouts at 1 kHz: std_msgs/Float64,
rosgraph_msgs/Clock and sensor_msgs/JointState with fixed joint names. Built
message by message (the Python message class, then rclpy's serialize_message
or its conversion in publish) each costs 6-10 µs here; a layout whose bytes
are a template with holes at known offsets costs one struct.pack_into, or,
for a whole drive, one numpy assignment per field. rclpy's publish() takes
such bytes as they are (Publisher.publish_raw), and the recorder writes them.

The encoding is ROS 2's: a 4-byte encapsulation header (CDR little endian,
00 01 00 00), then each field aligned to its size (at most 8) from the end of
that header; a string is a uint32 length counting its NUL, the bytes and the
NUL; a sequence a uint32 count and its elements. The tests compare every
byte with rclpy's serialize_message except the alignment padding, which
rclpy leaves uninitialised (seen: 4e e4 7c after an empty frame_id).
No ROS imports.
"""

import struct

import numpy as np

_HEADER = b'\x00\x01\x00\x00'


class _Body:
    """A CDR body being laid out: its bytes so far, aligned from the header's end."""

    def __init__(self):
        self.data = bytearray()
        self.padding = []           # (start, end) in the message, header included

    def align(self, size):
        gap = -len(self.data) % size
        if gap:
            start = len(_HEADER) + len(self.data)
            self.padding.append((start, start + gap))
            self.data += b'\x00' * gap

    def uint32(self, value):
        self.align(4)
        self.data += struct.pack('<I', value)

    def string(self, text):
        raw = text.encode('utf-8') + b'\x00'
        self.uint32(len(raw))
        self.data += raw

    def hole(self, size, count=1):
        """Reserve `count` primitives of `size` bytes; return the offset in the message."""
        self.align(size)
        offset = len(_HEADER) + len(self.data)
        self.data += b'\x00' * (size * count)
        return offset


class Layout:
    """
    One message layout: a template and the offsets of its fields.

    fields: {name: (offset, numpy dtype, count)}; padding: the (start, end)
    byte ranges that only align; encode(**values) returns the bytes of one
    message, encode_many(n, **columns) an (n, size) uint8 array of n messages.
    """

    def __init__(self, template, padding, fields):
        """Keep the template (the whole message's bytes), its padding and field offsets."""
        self.template = bytes(template)
        self.padding = list(padding)
        self.size = len(self.template)
        self.fields = fields
        self._structs = {name: struct.Struct('<' + str(count) + dtype.char)
                         for name, (offset, dtype, count) in fields.items()}
        self.dtype = np.dtype({'names': list(fields),
                               'formats': [(dt.newbyteorder('<'), (n,)) if n > 1 else
                                           dt.newbyteorder('<')
                                           for _, dt, n in fields.values()],
                               'offsets': [f[0] for f in fields.values()],
                               'itemsize': self.size})

    def encode(self, **values):
        """Return one message's bytes; values: a number, or a sequence for a counted field."""
        buf = bytearray(self.template)
        for name, value in values.items():
            offset, _, count = self.fields[name]
            if count > 1:
                self._structs[name].pack_into(buf, offset, *value)
            else:
                self._structs[name].pack_into(buf, offset, value)
        return bytes(buf)

    def packer(self):
        """
        Return pack(*numbers): one message from every field's numbers, in offset order.

        One struct.pack of the whole message, the template's constant bytes
        passed as strings between the fields: about 1 µs, a third of encode().
        """
        order = sorted(self.fields.items(), key=lambda item: item[1][0])
        fmt, position, pieces = '<', 0, []
        for _, (offset, dtype, count) in order:
            constant = self.template[position:offset]
            fmt += f'{len(constant)}s{count}{dtype.char}'
            pieces.append((constant, count))
            position = offset + count * dtype.itemsize
        tail = self.template[position:]
        fmt += f'{len(tail)}s'
        packed = struct.Struct(fmt).pack
        slots = [(constant, count) for constant, count in pieces]

        def pack(*numbers):
            args, at = [], 0
            for constant, count in slots:
                args.append(constant)
                args.extend(numbers[at:at + count])
                at += count
            args.append(tail)
            return packed(*args)
        return pack

    def encode_many(self, count, **columns):
        """Return an (count, size) uint8 array: the messages of the given field columns."""
        out = np.empty(count, dtype=self.dtype)
        raw = out.view(np.uint8).reshape(count, self.size)
        raw[:] = np.frombuffer(self.template, dtype=np.uint8)
        for name, column in columns.items():
            column = np.asarray(column)
            target = out[name].shape
            # A one-name array field is a number a row: (count, 1) columns fit it.
            if column.ndim and column.shape != target and column.size == np.prod(target):
                column = column.reshape(target)
            out[name] = column
        return raw


def concatenate(layouts, prefixes):
    """
    One layout of several messages side by side (a row of a drive: each topic's message).

    Its fields are the parts' own, named prefix + name; .parts gives the
    (start, end) bytes of message i in a row.
    """
    fields, padding, parts, start = {}, [], [], 0
    for layout, prefix in zip(layouts, prefixes):
        for name, (offset, dtype, count) in layout.fields.items():
            fields[prefix + name] = (start + offset, dtype, count)
        padding += [(start + a, start + b) for a, b in layout.padding]
        parts.append((start, start + layout.size))
        start += layout.size
    combined = Layout(b''.join(layout.template for layout in layouts), padding, fields)
    combined.parts = parts
    return combined


def float64_layout():
    """std_msgs/msg/Float64: data."""
    body = _Body()
    offset = body.hole(8)
    return Layout(_HEADER + body.data, body.padding, {'data': (offset, np.dtype('f8'), 1)})


def int32_layout():
    """std_msgs/msg/Int32: data."""
    body = _Body()
    offset = body.hole(4)
    return Layout(_HEADER + body.data, body.padding, {'data': (offset, np.dtype('i4'), 1)})


def clock_layout():
    """rosgraph_msgs/msg/Clock: clock (sec, nanosec)."""
    body = _Body()
    sec = body.hole(4)
    nanosec = body.hole(4)
    return Layout(_HEADER + body.data, body.padding,
                  {'sec': (sec, np.dtype('i4'), 1), 'nanosec': (nanosec, np.dtype('u4'), 1)})


def joint_state_layout(names, frame_id=''):
    """sensor_msgs/msg/JointState with these joint names: stamp, position, velocity, effort."""
    body = _Body()
    sec = body.hole(4)
    nanosec = body.hole(4)
    body.string(frame_id)
    body.uint32(len(names))
    for name in names:
        body.string(name)
    fields = {'sec': (sec, np.dtype('i4'), 1), 'nanosec': (nanosec, np.dtype('u4'), 1)}
    for field in ('position', 'velocity', 'effort'):
        body.uint32(len(names))
        fields[field] = (body.hole(8, len(names)), np.dtype('f8'), len(names))
    return Layout(_HEADER + body.data, body.padding, fields)


def drivetrain_state_layout(inertia_names, coupling_names, frame_id=''):
    """
    drivetrain_sim_interfaces/msg/DrivetrainState with these inertia and coupling names.

    Fields: sec, nanosec; inertia_angles, inertia_speeds (one per inertia);
    coupling_twists, coupling_twist_rates, coupling_torques (one per
    coupling); engine_torque, load_torque, vehicle_speed, input_source
    (uint8), mean_torque, throttle, input_age.

    An empty float64 sequence is its count alone; rclpy's message is then
    longer than its fields by what Fast CDR's size estimate gives such a
    sequence's alignment: zeros at the end here, masked as padding.
    """
    body, fields = _state_body(inertia_names, coupling_names, frame_id, align_empty=False)
    estimate = len(_state_body(inertia_names, coupling_names, frame_id, align_empty=True)[0].data)
    if estimate > len(body.data):
        start = len(_HEADER) + len(body.data)
        body.padding.append((start, len(_HEADER) + estimate))
        body.data += b'\x00' * (estimate - len(body.data))
    return Layout(_HEADER + body.data, body.padding, fields)


def _state_body(inertia_names, coupling_names, frame_id, align_empty):
    body = _Body()
    fields = {'sec': (body.hole(4), np.dtype('i4'), 1),
              'nanosec': (body.hole(4), np.dtype('u4'), 1)}
    body.string(frame_id)
    for names, arrays in ((inertia_names, ('inertia_angles', 'inertia_speeds')),
                          (coupling_names, ('coupling_twists', 'coupling_twist_rates',
                                            'coupling_torques'))):
        body.uint32(len(names))
        for name in names:
            body.string(name)
        for field in arrays:
            body.uint32(len(names))
            if names:
                fields[field] = (body.hole(8, len(names)), np.dtype('f8'), len(names))
            elif align_empty:
                body.align(8)
    for field in ('engine_torque', 'load_torque', 'vehicle_speed'):
        fields[field] = (body.hole(8), np.dtype('f8'), 1)
    fields['input_source'] = (body.hole(1), np.dtype('u1'), 1)
    for field in ('mean_torque', 'throttle', 'input_age'):
        fields[field] = (body.hole(8), np.dtype('f8'), 1)
    return body, fields
