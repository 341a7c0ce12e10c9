"""Reference validity predicates of the frames, written from the byte tables of
docs/protocol.md and independent of protocol/ (own bitwise CRC, own field
offsets).  The property tests (tests/portable/protocol/test_proto_properties.py under
both runtimes, tests/host/protocol/test_decoder_properties.py with
hypothesis) and the fuzz targets compare every decoder's accept/reject with
these.  Portable: struct only.

Each ``*_valid(b)`` takes a bytes-like object of single bytes and returns True
iff the documented layout says the frame is acceptable (sequence rules
aside: the tests reset the decoders' sequence trackers).
"""
import struct


def crc_ccitt_bitwise(b, start, end):
    """CRC-16/CCITT-FALSE, bit by bit (poly 0x1021, init 0xFFFF, MSB first)."""
    c = 0xFFFF
    for i in range(start, end):
        c ^= b[i] << 8
        for _ in range(8):
            if c & 0x8000:
                c = ((c << 1) ^ 0x1021) & 0xFFFF
            else:
                c = (c << 1) & 0xFFFF
    return c


def crc_ok(b, n):
    """Bytes n-2, n-1 are the big-endian CRC-16/CCITT-FALSE of bytes 0..n-3."""
    c = crc_ccitt_bitwise(b, 0, n - 2)
    return b[n - 2] == c >> 8 and b[n - 1] == c & 0xFF


def fix_crc(b, n):
    """Write the CRC of b[0:n-2] into b[n-2:n] (b a bytearray); returns b."""
    c = crc_ccitt_bitwise(b, 0, n - 2)
    b[n - 2] = c >> 8
    b[n - 1] = c & 0xFF
    return b


# ---- SPI, protocol version 2 (docs/protocol.md §3) --------------------------
SPI_SYNC = 0xA2        # sync nibble 0xA, version 2
UP_LEN = 120
DOWN_LEN = 24
XFER_LEN = 120


def f32_parts(b, off):
    """(sign, biased exponent, fraction) of the little-endian IEEE-754
    binary32 at b[off:off+4], from its bit fields."""
    u = b[off] | (b[off + 1] << 8) | (b[off + 2] << 16) | (b[off + 3] << 24)
    return u >> 31, (u >> 23) & 0xFF, u & 0x7FFFFF


def f32_at(b, off):
    """The float32 at b[off:off+4] as this port's float (struct)."""
    return struct.unpack_from("<f", b, off)[0]


def f32_is_nan(b, off):
    s, e, f = f32_parts(b, off)
    return e == 255 and f != 0


def f32_is_zero(b, off):
    s, e, f = f32_parts(b, off)
    return e == 0 and f == 0


def f32_abs_le(b, off, num, den):
    """|x| <= num / den, exactly (integers only; False for inf and NaN):
    a normal binary32 is (2**23 + f) * 2**(e - 150), a subnormal f * 2**-149."""
    s, e, f = f32_parts(b, off)
    if e == 255:
        return False
    if e == 0:
        m, p = f, -149
    else:
        m, p = (1 << 23) | f, e - 150
    if p >= 0:
        return (m * den) << p <= num
    return m * den <= num << -p


def up_valid(b):
    if len(b) != UP_LEN or b[0] != SPI_SYNC or b[1] != 0x01 or not crc_ok(b, UP_LEN):
        return False
    if b[3] & 0x80:                                     # flag bit 7 reserved
        return False
    if struct.unpack_from("<I", b, 4)[0] >> 30:         # timestamp bits 30-31 reserved
        return False
    for k in range(4):                                  # sticks: -1 .. 1 or NaN
        o = 80 + 4 * k
        if not (f32_is_nan(b, o) or f32_abs_le(b, o, 1, 1)):
            return False
    for k in range(4):                                  # motors: 0 .. 1 (-0 is 0) or NaN
        o = 96 + 4 * k
        if not (f32_is_nan(b, o) or f32_is_zero(b, o)
                or (f32_parts(b, o)[0] == 0 and f32_abs_le(b, o, 1, 1))):
            return False
    return True


def down_valid(b):
    n = len(b)
    if n != DOWN_LEN and n != XFER_LEN:
        return False
    if b[0] != SPI_SYNC or b[1] != 0x02 or not crc_ok(b, DOWN_LEN):
        return False
    if b[20] & 0xFC or b[21]:
        return False
    for k in range(4):                                  # set-points finite, |x| <= 32.767
        if not f32_abs_le(b, 4 + 4 * k, 32767, 1000):
            return False
    return True


# ---- radio RX FIFO (docs/protocol.md §4) ------------------------------------
FC_ADDR = 0x46
REMOTE_ADDR = 0x52


def fifo_valid(b, role=None):
    """RX FIFO contents [len][addr][payload][RSSI][CRC_OK|LQI]; ``role``
    FC_ADDR (accept Commands only), REMOTE_ADDR (Telemetry only) or None."""
    n = len(b)
    if n < 5 or b[0] > 61 or n != b[0] + 3:
        return False
    if not b[n - 1] & 0x80:                             # CRC_OK
        return False
    if b[2] == 0x11:                                    # Command
        if b[0] != 12 or b[1] != FC_ADDR or role == REMOTE_ADDR:
            return False
        for k in range(4):
            v = struct.unpack_from("<h", b, 4 + 2 * k)[0]
            if not -10000 <= v <= 10000:
                return False
        return not (b[12] & 0xF8)
    if b[2] == 0x23:                                    # Telemetry, version 3
        if b[0] != 58 or b[1] != REMOTE_ADDR or role == FC_ADDR:
            return False
        if b[12] & 0xE0:
            return False
        if b[11] & 0x80 and not (b[11] == 0x80 and b[10] == 0x80):
            return False
        if b[14] > 7 or struct.unpack_from("<H", b, 15)[0] > 0x7FF:
            return False
        for off, lo, hi in _TLM_F32_RANGES:
            x = struct.unpack_from("<f", b, off)[0]
            if x == x and not lo <= x <= hi:            # NaN = unknown; +-inf fail
                return False
        return True
    return False


# float32 fields of Telemetry (versions 2 and 3): offset, range (docs/protocol.md §4)
_TLM_F32_RANGES = ((22, -1.0, 1.0), (26, -1.0, 1.0), (30, -1.0, 1.0), (34, -1.0, 1.0),
                   (38, -64.0, 64.0), (42, -64.0, 64.0), (46, -64.0, 64.0),
                   (50, 0.0, 64.0), (54, -64.0, 64.0))


# ---- serial link, protocol version 2 (docs/protocol.md §5) -------------------
SERIAL_MAX_RAW = 68                      # bytes between two delimiters
_PRINTABLE = range(0x20, 0x7F)


def cobs_decode_ref(e):
    """Textbook COBS decoding of a complete block sequence, or None."""
    out = bytearray()
    i = 0
    n = len(e)
    while i < n:
        code = e[i]
        if code == 0 or i + code > n:
            return None
        out.extend(e[i + 1:i + code])
        i += code
        if code != 0xFF and i < n:
            out.append(0)
    for b in e:
        if b == 0:
            return None
    return bytes(out)


def _f32_finite(b, off):
    x = struct.unpack_from("<f", b, off)[0]
    return x == x and x - x == 0.0


def _serial_payload_ok(t, p):
    n = len(p)
    if t == 0xB1:
        return n == 61 and fifo_valid(p, REMOTE_ADDR)
    if t == 0xB2:
        return n == 13 and fifo_valid(bytes(p) + b"\x80\x80", FC_ADDR)
    if t == 0xB3:
        return n == 3
    if t == 0xB4:
        return n == 7 and _f32_finite(p, 2) and p[6] <= 3
    if t == 0xB5:
        return n <= 60 and all(c in _PRINTABLE for c in p)
    if t == 0xB6:
        return n == 3 and not (p[2] & 0xF8)
    if t == 0xD6:
        return n == 3 and p[0] <= 1
    if t == 0xD1 or t == 0xD2:
        return n == 2
    if t == 0xD3:
        return n == 6 and _f32_finite(p, 2)
    if t == 0xD4:
        if n != 11:
            return False
        for k in range(4):
            if not -10000 <= struct.unpack_from("<h", p, 2 * k)[0] <= 10000:
                return False
        return not (p[8] & 0xF8)
    if t == 0xD5:
        return n == 3 and p[0] <= 2
    return False


def serial_chunk(chunk, direction=None):
    """The frame (type, seq, payload bytes) of the bytes between two
    delimiters, or None if the documented rules reject it.  ``direction``
    'pc' accepts only types 0xBx, 'remote' only 0xDx."""
    m = len(chunk)
    if m < 7 or m > SERIAL_MAX_RAW:
        return None
    e = chunk[:m - 3]
    t0, t1, t2 = chunk[m - 3], chunk[m - 2], chunk[m - 1]
    if not (t0 & 0x80 and t1 & 0x80 and t2 & 0x80) or t2 & 0x7C:
        return None
    c = crc_ccitt_bitwise(e, 0, len(e)) ^ 0xFFFF
    if c != ((t0 & 0x7F) << 9 | (t1 & 0x7F) << 2 | (t2 & 3)):
        return None
    f = cobs_decode_ref(e)
    if f is None or len(f) < 3 or f[0] != len(f):
        return None
    t = f[1]
    if direction == "pc" and t >> 4 != 0xB or direction == "remote" and t >> 4 != 0xD:
        return None
    if not _serial_payload_ok(t, f[3:]):
        return None
    return (t, f[2], bytes(f[3:]))


def serial_stream(data, direction=None):
    """Reference decoding of a byte stream (starting after a delimiter): the
    list of (type, seq, payload) of every acceptable frame completed by a
    0x00; an unfinished tail is not a frame yet."""
    out = []
    start = 0
    for i in range(len(data)):
        if data[i] == 0:
            if i > start:
                r = serial_chunk(data[start:i], direction)
                if r is not None:
                    out.append(r)
            start = i + 1
    return out


def cobs_encode_ref(data):
    """Textbook COBS encoding (split at zeros, prefix length + 1)."""
    out = bytearray()
    block = bytearray()
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out.extend(block)
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out.extend(block)
                block = bytearray()
    out.append(len(block) + 1)
    out.extend(block)
    return bytes(out)


def serial_wire(content):
    """00 COBS(content) T0 T1 T2 00 for any content bytes (the length byte is
    whatever content[0] says)."""
    e = cobs_encode_ref(content)
    c = crc_ccitt_bitwise(e, 0, len(e)) ^ 0xFFFF
    return (b"\x00" + e + bytes([0x80 | (c >> 9), 0x80 | ((c >> 2) & 0x7F), 0x80 | (c & 3)])
            + b"\x00")
