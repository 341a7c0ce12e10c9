"""Generate tests/golden/protocol_vectors.json from the byte tables of
docs/protocol.md -- independently of protocol/: frames are packed here with
explicit struct formats, CRC-16/CCITT-FALSE from CPython's binascii.crc_hqx,
a bitwise CC1101 CRC, a bitwise PN9 generator and a textbook COBS encoder.

Run: .venv/bin/python -m tests.golden.make_vectors   (rewrites the file)
"""
import binascii
import json
import os
import struct

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "protocol_vectors.json")


def crc_ccitt(data):
    return binascii.crc_hqx(bytes(data), 0xFFFF)


def crc_cc1101(data):
    crc = 0xFFFF
    for b in data:
        for i in range(7, -1, -1):
            bit = ((crc >> 15) ^ (b >> i)) & 1
            crc = (crc << 1) & 0xFFFF
            if bit:
                crc ^= 0x8005
    return crc


def pn9(n):
    reg, out = 0x1FF, []
    for _ in range(n):
        out.append(reg & 0xFF)
        for _ in range(8):
            reg = (reg >> 1) | (((reg >> 0) ^ (reg >> 5)) & 1) << 8
    return out


def cobs(data):
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += bytes([255]) + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)


def r9(x):
    return round(x, 9)


def f32(x):
    """The binary32 value of x as a double (exact) for JSON, which has no NaN
    and no infinity: None for NaN, "inf" / "-inf" for the infinities."""
    v = struct.unpack("<f", struct.pack("<f", x))[0]
    if v != v:
        return None
    if v in (float("inf"), float("-inf")):
        return "inf" if v > 0 else "-inf"
    return v


# ---- SPI link, protocol version 2: 0xA2, float32 fields (docs/protocol.md §3)
SPI_UP_FMT = "<BBBBI" + "f" * 26 + "HHH"     # bytes 0..117, then the CRC big-endian
SPI_DOWN_FMT = "<BBBBffffBB"                  # bytes 0..21, then the CRC big-endian


def spi_up(seq, flags, t_us, acc, gyro, aacc, rng, q, z, vz, v, i, sticks, motors, cnt,
           raw=None):
    """An UP frame; ``raw`` {byte offset: 4 bytes} overrides float fields
    with exact bit patterns (NaN payloads, -0.0, edges)."""
    body = bytearray(struct.pack(SPI_UP_FMT, 0xA2, 0x01, seq, flags, t_us, *acc, *gyro, *aacc,
                                 rng, *q, z, vz, v, i, *sticks, *motors, *cnt))
    for off, word in (raw or {}).items():
        body[off:off + 4] = word
    frame = bytes(body) + struct.pack(">H", crc_ccitt(body))
    vals = [f32(x) for x in struct.unpack_from("<" + "f" * 26, body, 8)]
    fields = {
        "seq": seq, "t_us": t_us,
        "acc": vals[0:3], "gyro": vals[3:6], "ang_acc": vals[6:9], "range_m": vals[9],
        "range_valid": bool(flags & 4), "q": vals[10:14], "z": vals[14], "vz": vals[15],
        "battery_v": vals[16], "battery_a": vals[17], "sticks": vals[18:22],
        "input_source": 1 if flags & 8 else 0, "companion_active": bool(flags & 16),
        "armed": bool(flags & 1), "failsafe": bool(flags & 2), "radio_ok": bool(flags & 32),
        "kill": bool(flags & 64), "motors": vals[22:26],
        "radio_rx_ok": cnt[0], "radio_rx_bad": cnt[1], "spi_rx_bad": cnt[2]}
    return frame, fields


def spi_down(seq, ack, ax, ay, yr, z, flags, fill=0, raw=None):
    body = bytearray(struct.pack(SPI_DOWN_FMT, 0xA2, 0x02, seq, ack, ax, ay, yr, z, flags, 0))
    for off, word in (raw or {}).items():
        body[off:off + 4] = word
    frame = bytes(body) + struct.pack(">H", crc_ccitt(body)) + bytes(fill)
    v = struct.unpack_from("<ffff", body, 4)
    fields = {"seq": seq, "ack_seq": ack, "ax": f32(v[0]), "ay": f32(v[1]),
              "yaw_rate": f32(v[2]), "z_sp": f32(v[3]),
              "wants_control": bool(flags & 1), "vision_ok": bool(flags & 2)}
    return frame, fields


def spi_v1(n, layout, crc_len):
    """A protocol version 1 frame (sync 0xA1; UP 72 bytes, DOWN 16 + fill)."""
    b = bytearray(n)
    b[0], b[1] = 0xA1, layout
    b[crc_len - 2:crc_len] = struct.pack(">H", crc_ccitt(b[:crc_len - 2]))
    return bytes(b)


def cmd_fifo(seq, sticks, sw):
    return struct.pack("<BBBBhhhhB", 12, 0x46, 0x11, seq, *sticks, sw)


def cmd_fields(seq, sticks, sw):
    return {"seq": seq, "alt_rate": r9(sticks[0] * 1e-4), "yaw_rate": r9(sticks[1] * 1e-4),
            "pitch": r9(sticks[2] * 1e-4), "roll": r9(sticks[3] * 1e-4),
            "input_source": sw & 1, "arm": bool(sw & 2), "kill": bool(sw & 4)}


def rssi_dbm(raw):
    return (raw if raw < 128 else raw - 256) / 2.0 - 74.0


F32_NAN = struct.unpack("<f", struct.pack("<I", 0x7FC00000))[0]


def f32(x):
    """The float32 nearest to x, as a Python float (what the wire carries)."""
    return struct.unpack("<f", struct.pack("<f", x))[0]


# Telemetry version 3 (docs/protocol.md §4): the version 1 fields, then supervisor state,
# condition bits, 5 event counters, q w x y z, gyro x y z, range, vz (float32) -- version 2
# -- then the board's overrun counter (u8, modulo 256) -- version 3
TLM_V2 = dict(state=0, conds=0, ev=(0, 0, 0, 0, 0), q=(1.0, 0.0, 0.0, 0.0), g=(0.0, 0.0, 0.0),
              rng=0.0, vz=0.0, overruns=0)


def tlm_fifo(seq, mv, ca, zmm, rssi, lqi, st, cseq, v2=None, length=58, typ=0x23):
    x = dict(TLM_V2, **(v2 or {}))
    return struct.pack("<BBBBHhhBBBBBH5B4f3fffB", length, 0x52, typ, seq, mv, ca, zmm, rssi, lqi,
                       st, cseq, x["state"], x["conds"], *x["ev"], *x["q"], *x["g"], x["rng"],
                       x["vz"], x["overruns"])


def tlm_fifo_v2(seq, mv, ca, zmm, rssi, lqi, st, cseq, v2=None):
    """A version 2 Telemetry (type 0x22, length 57: no overrun byte)."""
    x = dict(TLM_V2, **(v2 or {}))
    return struct.pack("<BBBBHhhBBBBBH5B4f3fff", 57, 0x52, 0x22, seq, mv, ca, zmm, rssi, lqi,
                       st, cseq, x["state"], x["conds"], *x["ev"], *x["q"], *x["g"], x["rng"],
                       x["vz"])


def _f(x):
    x = f32(x)
    return None if x != x else x


def tlm_fields(seq, mv, ca, zmm, rssi, lqi, st, cseq, v2=None):
    heard = lqi != 0x80
    x = dict(TLM_V2, **(v2 or {}))
    q, g, ev = x["q"], x["g"], x["ev"]
    return {"seq": seq, "battery_v": r9(mv * 0.001), "battery_a": r9(ca * 0.01),
            "z": r9(zmm * 0.001), "fc_heard": heard,
            "fc_rssi_dbm": rssi_dbm(rssi) if heard else None, "fc_lqi": lqi if heard else 0,
            "armed": bool(st & 1), "failsafe": bool(st & 2), "companion_active": bool(st & 4),
            "kill": bool(st & 8), "input_source": 1 if st & 16 else 0, "cmd_seq": cseq,
            "sup_state": x["state"], "conds": x["conds"], "ev_deadman": ev[0], "ev_kill": ev[1],
            "ev_sensor_fault": ev[2], "ev_companion_lost": ev[3], "ev_failsafe_land": ev[4],
            "qw": _f(q[0]), "qx": _f(q[1]), "qy": _f(q[2]), "qz": _f(q[3]),
            "gx": _f(g[0]), "gy": _f(g[1]), "gz": _f(g[2]), "range_m": _f(x["rng"]),
            "vz": _f(x["vz"]), "overruns": x["overruns"]}


def air(fifo_wo_status, whiten):
    a = bytearray(fifo_wo_status) + struct.pack(">H", crc_cc1101(fifo_wo_status))
    if whiten:
        p = pn9(len(a))
        a = bytearray(x ^ y for x, y in zip(a, p))
    return bytes(a)


def serial_frame_v1(typ, seq, payload):
    # protocol version 1 (before issue 18): COBS(type seq payload CRC-CCITT-FALSE)
    c = bytes([typ, seq]) + bytes(payload)
    c += struct.pack(">H", crc_ccitt(c))
    return b"\x00" + cobs(c) + b"\x00"


def crc_genibus(data):
    # CRC-16/GENIBUS: CCITT-FALSE with final XOR 0xFFFF (check value 0xD64E)
    return crc_ccitt(data) ^ 0xFFFF


def serial_trailer(crc):
    return bytes([0x80 | (crc >> 9), 0x80 | ((crc >> 2) & 0x7F), 0x80 | (crc & 3)])


def serial_stuffed(e):
    """00 e T0 T1 T2 00 for already COBS-encoded bytes e."""
    return b"\x00" + bytes(e) + serial_trailer(crc_genibus(e)) + b"\x00"


def serial_frame(typ, seq, payload, n=None):
    """Protocol version 2: 00 COBS([n][type][seq][payload]) T0 T1 T2 00."""
    body = bytes([typ, seq]) + bytes(payload)
    c = bytes([len(body) + 1 if n is None else n]) + body
    return serial_stuffed(cobs(c))


def _json_safe(x):
    """JSON has no NaN and no infinity: NaN -> None, +-inf -> "inf" / "-inf"
    (what tests/portable/protocol/test_proto_golden.py reads back)."""
    if isinstance(x, float):
        if x != x:
            return None
        if x in (float("inf"), float("-inf")):
            return "inf" if x > 0 else "-inf"
        return x
    if isinstance(x, dict):
        return dict((k, _json_safe(val)) for k, val in x.items())
    if isinstance(x, (list, tuple)):
        return [_json_safe(val) for val in x]
    return x


def main():
    v = []

    def add(name, kind, data, fields=None, expect="ok", **extra):
        e = {"name": name, "kind": kind, "hex": bytes(data).hex(), "expect": expect}
        if fields is not None:
            e["fields"] = fields
        e.update(extra)
        v.append(e)

    # ---- SPI up (protocol version 2).  The first two carry values exact in 22
    # significant bits, so that a board whose floats keep 30 bits (OBJ_REPR_C)
    # re-encodes them byte-exact as well; "full" vectors need float32 floats.
    inf = float("inf")
    f, fl = spi_up(0, 0x01 | 0x04 | 0x20, 123456, (0.0, 0.0, 9.8125), (0.0078125, -0.015625, 0.03125),
                   (1.0, -1.0, 0.0), 0.78125, (1.0, 0.0, 0.0, 0.0), 0.78125, -0.0048828125,
                   11.125, 0.0, (0.0, 0.0, 0.0, 0.0), (0.5, 0.5, 0.5, 0.5), (100, 2, 0))
    add("up hover, level, armed", "spi_up", f, fl)
    f2, fl2 = spi_up(1, 0x02 | 0x08 | 0x10 | 0x40, (1 << 30) - 1, (-163.75, 163.75, -1024.0),
                     (32.75, -32.75, 0.001953125), (-327.5, 0.0625, 327.5), 65.5,
                     (0.70703125, 0.70703125, 0.0, 0.0), -32.75, 32.75, 65.5, -327.5,
                     (-1.0, 1.0, 0.0001220703125, -0.0001220703125), (0.0, 1.0, 0.0001220703125, 0.999755859375),
                     (65535, 65535, 65535),
                     raw={80 + 12: b"\x00\x00\xc0\x7f", 96 + 0: b"\x00\x00\x00\x80"})
    add("up extremes, failsafe, kill, NaN stick, -0.0 motor", "spi_up", f2, fl2)
    f3, fl3 = spi_up(2, 0x01, 4000, (0.1, -0.2, 9.81), (0.01, -0.02, 0.03), (0.3, 0.0, -0.7), 0.78,
                     (0.9998, 0.01, -0.02, 0.003), 0.78, -0.005, 11.1, 1.7, (0.25, -0.3333, 0.1, 0.0),
                     (0.51, 0.49, 0.5, 0.52), (7, 0, 1))
    add("up hover, full float32 precision", "spi_up", f3, fl3, full=True)
    f4, fl4 = spi_up(3, 0x00, 0, (inf, -inf, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0,
                     (1.0, 0.0, 0.0, 0.0), 3.4028234663852886e38, -3.4028234663852886e38, 0.0, 0.0,
                     (0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), (0, 0, 0),
                     raw={16: b"\x00\x00\xc0\x7f", 44: b"\x00\x00\x00\x80"})
    add("up inf, NaN and float32 max in unbounded fields", "spi_up", f4, fl4, full=True)
    bad = bytearray(f)
    bad[30] ^= 0x10
    add("up one bit flipped", "spi_up", bad, expect="crc")
    bad = bytearray(f)
    bad[0] = 0x5A
    add("up bad sync", "spi_up", bad, expect="bad_sync")
    bad = bytearray(f)
    bad[0] = 0xA3
    add("up wrong version", "spi_up", bad, expect="bad_version")
    add("up version 1 frame (72 bytes)", "spi_up", spi_v1(72, 0x01, 72), expect="bad_version")
    add("up truncated", "spi_up", f[:119], expect="bad_length")
    for name, off, word in (("stick above 1", 80, b"\x01\x00\x80\x3f"),
                            ("stick -inf", 84, b"\x00\x00\x80\xff"),
                            ("motor below 0", 96, b"\x01\x00\x00\x80"),
                            ("motor above 1", 108, b"\x01\x00\x80\x3f")):
        add("up " + name, "spi_up", spi_up(4, 0, 0, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0,
                                           (1.0, 0.0, 0.0, 0.0), 0.0, 0.0, 0.0, 0.0, (0.0,) * 4,
                                           (0.0,) * 4, (0, 0, 0), raw={off: word})[0],
            expect="bad_value")
    add("up reserved flag bit 7", "spi_up",
        spi_up(5, 0x80, 0, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0, 0.0,
               0.0, 0.0, (0.0,) * 4, (0.0,) * 4, (0, 0, 0))[0], expect="bad_value")
    add("up reserved timestamp bit 30", "spi_up",
        spi_up(6, 0, 1 << 30, (0.0,) * 3, (0.0,) * 3, (0.0,) * 3, 0.0, (1.0, 0.0, 0.0, 0.0), 0.0,
               0.0, 0.0, 0.0, (0.0,) * 4, (0.0,) * 4, (0, 0, 0))[0], expect="bad_value")
    # ---- SPI down (protocol version 2)
    f, fl = spi_down(0, 0, 0.5, -0.25, 0.125, 1.0, 0x03, fill=96)
    add("down full transfer, wants control", "spi_down", f, fl)
    sp_max = b"\x68\x11\x03\x42"          # 32.766998291015625: the largest float32 <= 32.767
    f, fl = spi_down(1, 255, -32.75, 32.75, -0.0009765625, 0.0, 0x00,
                     raw={16: sp_max})
    add("down 24-byte frame, extremes", "spi_down", f, fl, full=True)
    f, fl = spi_down(7, 8, 0.3, -0.7, 0.1, 1.2, 0x02, fill=96)
    add("down full float32 precision", "spi_down", f, fl, full=True)
    for name, off, word in (("NaN set-point", 4, b"\x00\x00\xc0\x7f"),
                            ("inf set-point", 8, b"\x00\x00\x80\x7f"),
                            ("-inf set-point", 12, b"\x00\x00\x80\xff"),
                            ("set-point above 32.767", 16, b"\x69\x11\x03\x42"),
                            ("set-point below -32.767", 4, b"\x69\x11\x03\xc2")):
        add("down " + name, "spi_down", spi_down(2, 0, 0.0, 0.0, 0.0, 0.0, 0x00, raw={off: word})[0],
            expect="bad_value")
    f, fl = spi_down(3, 0, 0.0, 0.0, 0.0, 0.0, 0x04)
    add("down reserved flag bit", "spi_down", f, expect="bad_value")
    bad = bytearray(spi_down(3, 0, 0.0, 0.0, 0.0, 0.0, 0x00)[0])
    bad[21] = 1
    bad[22:24] = struct.pack(">H", crc_ccitt(bad[:22]))
    add("down reserved byte", "spi_down", bad, expect="bad_value")
    bad = bytearray(spi_down(4, 0, 1.0, 2.0, 3.0, 4.0, 1)[0])
    bad[5] ^= 0x01
    add("down one bit flipped", "spi_down", bad, expect="crc")
    add("down version 1 frame (16 bytes)", "spi_down", spi_v1(16, 0x02, 16), expect="bad_version")
    add("down version 1 transfer (72 bytes)", "spi_down", spi_v1(72, 0x02, 16),
        expect="bad_version")
    add("down 25 bytes", "spi_down", spi_down(5, 0, 0.0, 0.0, 0.0, 0.0, 0, fill=1)[0],
        expect="bad_length")
    # ---- radio
    p = cmd_fifo(7, (5000, 0, -2500, 10000), 0x02)
    add("command FIFO, armed", "radio_fifo", p + bytes([0x1C, 0x80 | 5]),
        dict(cmd_fields(7, (5000, 0, -2500, 10000), 0x02), rssi_dbm=rssi_dbm(0x1C), lqi=5))
    add("command on air, whitened", "radio_air", air(p, True), cmd_fields(7, (5000, 0, -2500, 10000), 2),
        whitening=True)
    p2 = cmd_fifo(8, (-10000, 1, 2, 3), 0x05)
    add("command on air, plain, kill", "radio_air", air(p2, False), cmd_fields(8, (-10000, 1, 2, 3), 5),
        whitening=False)
    add("command CRC_OK clear", "radio_fifo", p + bytes([0x1C, 5]), expect="crc")
    add("command stick code out of range", "radio_fifo",
        cmd_fifo(9, (10001, 0, 0, 0), 0) + bytes([0x1C, 0x85]), expect="bad_value")
    add("command wrong address", "radio_fifo",
        bytes([12, 0x52]) + cmd_fifo(9, (0, 0, 0, 0), 0)[2:] + bytes([0x1C, 0x85]), expect="bad_addr")
    add("length byte 62", "radio_fifo", bytes([62]) + bytes(62) + bytes([0, 0x80]), expect="bad_length")
    # a hovering, armed drone yawed 30 deg (q = cos 15, 0, 0, sin 15), rolling slowly
    hover = dict(state=2, conds=0x001 | 0x002 | 0x010, ev=(1, 0, 0, 2, 0),
                 q=(0.9659258, 0.0, 0.0, 0.2588190), g=(0.25, -0.125, 0.0), rng=0.78, vz=-0.05,
                 overruns=3)
    t = tlm_fifo(3, 10700, 0, 780, 0xD0, 12, 0x01, 7, hover)
    add("telemetry FIFO, figure 5.4 values", "radio_fifo", t + bytes([0xF0, 0x80 | 3]),
        dict(tlm_fields(3, 10700, 0, 780, 0xD0, 12, 0x01, 7, hover), rssi_dbm=rssi_dbm(0xF0), lqi=3))
    edge = dict(state=7, conds=0x7FF, ev=(255, 255, 0, 1, 128), q=(-1.0, 1.0, -0.5, F32_NAN),
                g=(-64.0, 64.0, F32_NAN), rng=64.0, vz=-64.0, overruns=255)
    t2 = tlm_fifo(4, 12600, -150, -20, 0x80, 0x80, 0x1E, 200, edge)
    add("telemetry on air, whitened, FC not heard, range edges and NaN", "radio_air", air(t2, True),
        tlm_fields(4, 12600, -150, -20, 0x80, 0x80, 0x1E, 200, edge), whitening=True)
    unknown = dict(rng=F32_NAN, vz=F32_NAN, g=(F32_NAN, F32_NAN, F32_NAN))
    t3 = tlm_fifo(5, 0xFFFF, -32768, -32768, 0x80, 0x80, 0x00, 0, unknown)
    add("telemetry invalid codes and NaN", "radio_fifo", t3 + bytes([0x10, 0x80 | 9]),
        dict(tlm_fields(5, 0xFFFF, -32768, -32768, 0x80, 0x80, 0, 0, unknown),
             battery_v=None, battery_a=None, z=None, rssi_dbm=rssi_dbm(0x10), lqi=9))
    st_ok = bytes([0xF0, 0x83])
    add("telemetry version 1 (type 0x21, 13 bytes)", "radio_fifo",
        struct.pack("<BBBBHhhBBBB", 13, 0x52, 0x21, 1, 11000, 0, 0, 0xD0, 1, 0, 0) + st_ok,
        expect="bad_version")
    add("telemetry version 2 (type 0x22, 57 bytes)", "radio_fifo",
        tlm_fifo_v2(6, 11000, 0, 0, 0xD0, 1, 0, 0) + st_ok, expect="bad_version")
    add("telemetry wrong length byte", "radio_fifo", tlm_fifo(6, 1, 0, 0, 0, 1, 0, 0, length=57)[:-1]
        + st_ok, expect="bad_length")
    for name, v2 in (("supervisor state 8", dict(state=8)),
                     ("conds reserved bit 11", dict(conds=0x800)),
                     ("quaternion component above 1", dict(q=(f32(1.0000001), 0.0, 0.0, 0.0))),
                     ("body rate +inf", dict(g=(float("inf"), 0.0, 0.0))),
                     ("body rate beyond 64 rad/s", dict(g=(0.0, -64.00001, 0.0))),
                     ("negative range", dict(rng=-0.001)),
                     ("vertical speed -inf", dict(vz=float("-inf")))):
        add("telemetry " + name, "radio_fifo", tlm_fifo(6, 11000, 0, 0, 0xD0, 1, 0, 0, v2) + st_ok,
            expect="bad_value")
    # ---- serial (protocol version 2); type bytes: 0xB1.. remote -> PC, 0xD1.. PC -> remote
    tl = t + bytes([0xF0, 0x80 | 3])
    add("serial telemetry relay", "serial", serial_frame(0xB1, 0, tl),
        dict(tlm_fields(3, 10700, 0, 780, 0xD0, 12, 0x01, 7, hover), rssi_dbm=rssi_dbm(0xF0),
             lqi=3), msg="Telemetry")
    add("serial command echo", "serial", serial_frame(0xB2, 1, p),
        dict(cmd_fields(7, (5000, 0, -2500, 10000), 0x02), lqi=0, rssi_dbm=None), msg="Command")
    add("serial pong", "serial", serial_frame(0xB3, 2, struct.pack("<HB", 0xBEEF, 2)),
        {"link_seq": 2, "token": 0xBEEF, "version": 2}, msg="Pong")
    add("serial param value", "serial", serial_frame(0xB4, 3, struct.pack("<HfB", 4, -0.75, 2)),
        {"link_seq": 3, "param_id": 4, "value": -0.75, "status": 2}, msg="ParamValue")
    add("serial text", "serial", serial_frame(0xB5, 4, b"low battery"),
        {"link_seq": 4, "text": "low battery"}, msg="Text")
    add("serial empty text", "serial", serial_frame(0xB5, 5, b""),
        {"link_seq": 5, "text": ""}, msg="Text")
    add("serial ping", "serial", serial_frame(0xD1, 5, struct.pack("<H", 0x1234)),
        {"link_seq": 5, "token": 0x1234}, msg="Ping")
    add("serial param read", "serial", serial_frame(0xD2, 0, struct.pack("<H", 0)),
        {"link_seq": 0, "param_id": 0}, msg="ParamRead")
    add("serial param write", "serial", serial_frame(0xD3, 6, struct.pack("<Hf", 3, 0.25)),
        {"link_seq": 6, "param_id": 3, "value": 0.25}, msg="ParamWrite")
    add("serial stick override", "serial",
        serial_frame(0xD4, 7, struct.pack("<hhhhBH", 1000, -1000, 0, 10000, 0x03, 500)),
        {"link_seq": 7, "alt_rate": 0.1, "yaw_rate": -0.1, "pitch": 0.0, "roll": 1.0,
         "input_source": 1, "arm": True, "kill": False, "timeout_s": 0.5}, msg="StickOverride")
    add("serial set mode quiet", "serial", serial_frame(0xD5, 8, struct.pack("<BH", 2, 0x0100)),
        {"link_seq": 8, "mode": 2, "token": 0x0100}, msg="SetMode")
    add("serial set arm (PC disarm)", "serial", serial_frame(0xD6, 11, struct.pack("<BH", 0, 0xA55A)),
        {"link_seq": 11, "arm": 0, "token": 0xA55A}, msg="SetArm")
    add("serial arm status: switch on, PC disarm latched", "serial",
        serial_frame(0xB6, 12, struct.pack("<HB", 0xA55A, 0x03)),
        {"link_seq": 12, "token": 0xA55A, "flags": 0x03}, msg="ArmStatus")
    add("serial set arm 2", "serial", serial_frame(0xD6, 9, struct.pack("<BH", 2, 0)),
        expect="bad_value")
    add("serial arm status reserved flag", "serial",
        serial_frame(0xB6, 9, struct.pack("<HB", 1, 0x08)), expect="bad_value")
    good = serial_frame(0xD1, 9, struct.pack("<H", 1))
    bad = bytearray(good)
    bad[3] ^= 0x40
    add("serial bit flip", "serial", bad, expect="crc")
    bad = bytearray(good)
    bad[-2] = 0x84
    add("serial trailer spare bit", "serial", bad, expect="crc")
    add("serial length byte wrong", "serial", serial_frame(0xD1, 9, struct.pack("<H", 1), n=6),
        expect="bad_length")
    add("serial unknown type", "serial", serial_frame(0xD7, 9, b"\x01"), expect="bad_type")
    add("serial ping wrong payload length", "serial", serial_frame(0xD1, 9, b"\x01"),
        expect="bad_length")
    add("serial param status 200", "serial",
        serial_frame(0xB4, 9, struct.pack("<HfB", 4, 1.0, 200)), expect="bad_value")
    add("serial param value inf", "serial",
        serial_frame(0xB4, 9, struct.pack("<HfB", 4, float("inf"), 0)), expect="bad_value")
    add("serial set mode 3", "serial", serial_frame(0xD5, 9, struct.pack("<BH", 3, 0)),
        expect="bad_value")
    add("serial stick code 10001", "serial",
        serial_frame(0xD4, 9, struct.pack("<hhhhBH", 10001, 0, 0, 0, 0, 0)), expect="bad_value")
    add("serial switches reserved bit", "serial",
        serial_frame(0xD4, 9, struct.pack("<hhhhBH", 0, 0, 0, 0, 0x08, 0)), expect="bad_value")
    add("serial text not printable", "serial", serial_frame(0xB5, 9, b"bell\x07"),
        expect="bad_value")
    add("serial COBS blocks inconsistent", "serial", serial_stuffed(b"\x06\x05\xd1\x09"),
        expect="bad_sync")
    add("serial version 1 frame", "serial", serial_frame_v1(0x81, 9, struct.pack("<H", 1)),
        expect="bad_version")
    add("serial too long", "serial", b"\x00" + bytes([7] * 69) + b"\x00", expect="overflow")
    add("serial echo of a PC frame, at the PC", "serial",
        serial_frame(0xD1, 9, struct.pack("<H", 1)), expect="bad_addr", direction="to_pc")
    add("serial garbage then ping", "serial",
        b"\x13\x37garbage\x00" + serial_frame(0xD1, 10, struct.pack("<H", 2)),
        {"link_seq": 10, "token": 2}, msg="Ping", expect_rejects=1)
    # CRC check values of the CRC functions themselves
    add("crc ccitt-false 123456789", "crc_ccitt", b"123456789", {"crc": crc_ccitt(b"123456789")})
    add("crc cc1101 123456789", "crc_cc1101", b"123456789", {"crc": crc_cc1101(b"123456789")})
    add("crc genibus 123456789", "crc_genibus", b"123456789", {"crc": crc_genibus(b"123456789")})
    add("pn9 first 16 bytes", "pn9", bytes(pn9(16)))
    with open(OUT, "w") as fh:
        json.dump({"format": 2, "vectors": _json_safe(v)}, fh, indent=1, allow_nan=False)
    print("wrote %s (%d vectors)" % (OUT, len(v)))


if __name__ == "__main__":
    main()
