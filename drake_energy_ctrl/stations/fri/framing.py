"""FRI 2.7 framing (variant C, SDK 2.7, "FRI 3.0"): ``[uint32 LE length][protobuf][uint32 LE CRC-32]``.

FRI 1.x and 2.5 send the serialized protobuf message as the datagram; FRI 2.7
wraps it in a length field and a CRC-32 (the standard reflected CRC-32,
``zlib.crc32``), both little-endian; the 8 framing bytes count towards the
1500-byte datagram limit.  :func:`length_crc_unframe` rejects a frame whose length
field or CRC does not match with :class:`~drake_energy_ctrl.stations.fri.messages.FriDecodeError`.
``stations/fri/codec.py``'s ``FriV27Codec`` frames with these.
"""

from __future__ import annotations

import struct
import zlib

from drake_energy_ctrl.stations.fri.messages import FriDecodeError

_U32 = struct.Struct("<I")


def length_crc_frame(payload: bytes) -> bytes:
    """FRI 2.7 framing (variant C): ``[u32 LE len][payload][u32 LE CRC-32]``.

    The CRC is the standard reflected CRC-32 (``zlib.crc32``) of the payload.
    """
    return _U32.pack(len(payload)) + payload + _U32.pack(zlib.crc32(payload) & 0xFFFFFFFF)


def length_crc_unframe(datagram: bytes) -> bytes:
    """Inverse of :func:`length_crc_frame`; raises :class:`FriDecodeError`."""
    if len(datagram) < 8:
        raise FriDecodeError(f"frame of {len(datagram)} bytes is shorter than 8")
    (length,) = _U32.unpack_from(datagram, 0)
    if length != len(datagram) - 8:
        raise FriDecodeError(f"frame length field {length} != payload size {len(datagram) - 8}")
    payload = bytes(datagram[4 : 4 + length])
    (crc,) = _U32.unpack_from(datagram, 4 + length)
    if crc != zlib.crc32(payload) & 0xFFFFFFFF:
        raise FriDecodeError("frame CRC-32 mismatch")
    return payload
