"""CC1101 packet model and the Command / Telemetry messages."""
import math
from protocol import radio
from protocol.common import rssi_to_raw, raw_to_rssi
from testkit.support import Lcg, assert_close


def _cmd(seq=1):
    c = radio.Command()
    c.seq = seq
    c.alt_rate = 0.25
    c.yaw_rate = -0.5
    c.pitch = 0.75
    c.roll = -1.0
    c.arm = True
    c.input_source = radio.INPUT_COMPANION
    return c


def test_rssi_formula_datasheet():
    # datasheet: dBm = raw/2 - 74 for raw < 128, (raw - 256)/2 - 74 otherwise
    assert raw_to_rssi(0) == -74.0
    assert raw_to_rssi(127) == -10.5
    assert raw_to_rssi(128) == -138.0
    assert raw_to_rssi(0xFF) == -74.5
    for raw in range(256):
        assert rssi_to_raw(raw_to_rssi(raw)) == raw
    assert rssi_to_raw(0.0) == 127 and rssi_to_raw(-500.0) == 128   # saturate


def test_air_layout_and_crc():
    p = radio.encode_command(_cmd())
    assert p[0] == radio.COMMAND_LEN and p[1] == radio.FC_ADDR and len(p) == 13
    a = radio.to_air(p)
    assert len(a) == 15 and a[:13] == bytes(p)
    from protocol.crc import crc_cc1101
    c = crc_cc1101(p)
    assert a[13] == c >> 8 and a[14] == c & 0xFF      # CRC sent MSB first
    w = radio.to_air(p, True)
    assert w[0] == p[0] ^ 0xFF and w[1] == p[1] ^ 0xE1   # PN9 covers length byte on


def test_command_round_trip_air_and_fifo():
    d = radio.RadioDecoder(radio.FC_ADDR)
    for i, wh in enumerate((False, True)):
        c = _cmd(i)
        m = radio.decode_air(radio.to_air(radio.encode_command(c), wh), -71.5, 17, wh, d)
        assert isinstance(m, radio.Command)
        assert m.seq == i and m.arm and not m.kill and m.input_source == radio.INPUT_COMPANION
        assert_close(m.alt_rate, 0.25, 1e-9)
        assert_close(m.roll, -1.0, 1e-9)
        assert m.rssi_dbm == -71.5 and m.lqi == 17
    assert d.stats.ok == 2


def test_command_sticks_saturate_nan_raises():
    c = radio.Command()
    c.pitch = 3.0
    c.roll = -7.0
    m = radio.decode_packet(radio.append_status(radio.encode_command(c), -50, 1))
    assert m.pitch == 1.0 and m.roll == -1.0
    c.alt_rate = float("nan")
    try:
        radio.encode_command(c)
    except ValueError:
        return
    raise AssertionError("NaN stick encoded")


def test_telemetry_round_trip():
    t = radio.Telemetry()
    t.seq = 9
    t.battery_v = 10.7
    t.battery_a = 12.34
    t.z = 0.78
    t.fc_heard = True
    t.fc_rssi_dbm = -90.5
    t.fc_lqi = 33
    t.armed = True
    t.cmd_seq = 77
    d = radio.RadioDecoder(radio.REMOTE_ADDR)
    m = d.decode(radio.receive(radio.to_air(radio.encode_telemetry(t), True), -40.0, 2, True))
    assert isinstance(m, radio.Telemetry)
    assert_close(m.battery_v, 10.7, 5e-4)
    assert_close(m.battery_a, 12.34, 5e-3)
    assert_close(m.z, 0.78, 5e-4)
    assert m.fc_heard and m.fc_rssi_dbm == -90.5 and m.fc_lqi == 33
    assert m.armed and not m.failsafe and m.cmd_seq == 77 and m.rssi_dbm == -40.0
    t.fc_heard = False
    t.seq = 10
    m = d.decode(radio.append_status(radio.encode_telemetry(t), -40.0, 2))
    assert not m.fc_heard and math.isnan(m.fc_rssi_dbm)


def test_address_filter_by_role():
    fc = radio.RadioDecoder(radio.FC_ADDR)
    t = radio.append_status(radio.encode_telemetry(radio.Telemetry()), -40, 1)
    assert fc.decode(t) is None and fc.stats.get("bad_addr") == 1


def test_chip_model_drops():
    p = radio.encode_command(_cmd())
    a = bytearray(radio.to_air(p))
    assert radio.receive(a[:-1]) is None                 # truncated
    b = bytearray(a)
    b[0] = 62
    assert radio.receive(b) is None                      # length byte > 61
    b = bytearray(a)
    b[5] ^= 4
    f = radio.receive(b)
    assert f is not None and not (f[-1] & 0x80)          # kept, CRC_OK clear
    assert radio.receive(b, autoflush=True) is None
    assert radio.receive(a, addr=radio.REMOTE_ADDR) is None
    d = radio.RadioDecoder()
    assert d.decode(f) is None and d.stats.get("crc") == 1


def test_every_single_bit_flip_on_air_rejected():
    for wh in (False, True):
        a = radio.to_air(radio.encode_command(_cmd()), wh)
        for bit in range(len(a) * 8):
            b = bytearray(a)
            b[bit >> 3] ^= 1 << (bit & 7)
            d = radio.RadioDecoder()
            assert radio.decode_air(b, -60, 5, wh, d) is None, (wh, bit)


def test_garbage_never_raises():
    r = Lcg(17)
    d = radio.RadioDecoder()
    for i in range(300):
        n = r.next_u31() % 70
        b = bytearray([r.next_u31() & 0xFF for _ in range(n)])
        if n > 3 and i & 1:
            b[0] = n - 3
        m = d.decode(b)
        if m is not None:   # only possible with CRC_OK set and a valid structure
            assert b[-1] & 0x80
    assert d.decode(None) is None and d.decode(12) is None


def _f32(x):
    import struct
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _tlm_v2():
    t = radio.Telemetry()
    t.seq = 11
    t.battery_v = 11.1
    t.sup_state = 3
    t.conds = 0x001 | 0x002 | 0x010 | 0x080
    t.ev_deadman = 2
    t.ev_kill = 300                    # counters are sent modulo 256
    t.ev_sensor_fault = 0
    t.ev_companion_lost = 255
    t.ev_failsafe_land = 1
    t.overruns = 259                   # version 3: modulo 256 like the event counters
    t.qw, t.qx, t.qy, t.qz = 0.9238795, 0.0, 0.3826834, 0.0   # 45 deg about y
    t.gx, t.gy, t.gz = 0.1, -2.5, 31.4
    t.range_m = 1.234
    t.vz = -0.35
    return t


def test_telemetry_v2_fields_round_trip_at_float32():
    t = _tlm_v2()
    p = radio.encode_telemetry(t)
    assert len(p) == 59 and p[0] == radio.TELEMETRY_LEN == 58 and p[2] == 0x23
    assert p[58] == 259 - 256
    m = radio.RadioDecoder(radio.REMOTE_ADDR).decode(radio.append_status(p, -50.0, 4))
    assert isinstance(m, radio.Telemetry)
    assert m.sup_state == 3 and m.conds == t.conds
    assert (m.ev_deadman, m.ev_kill, m.ev_sensor_fault, m.ev_companion_lost,
            m.ev_failsafe_land) == (2, 300 - 256, 0, 255, 1)
    assert m.overruns == 3
    for k in ("qw", "qx", "qy", "qz", "gx", "gy", "gz", "range_m", "vz"):
        assert getattr(m, k) == _f32(getattr(t, k)), k        # float32 of the value, exactly
    assert_close(m.battery_v, 11.1, 5e-4)


def test_telemetry_v2_saturates_and_keeps_nan():
    t = _tlm_v2()
    t.qw, t.qx = 1.5, -7.0
    t.gx, t.gy, t.gz = 1e300 if 1.0 + 2.0 ** -30 != 1.0 else 3e38, -65.0, float("nan")
    t.range_m = -0.5
    t.vz = float("inf")
    m = radio.decode_packet(radio.append_status(radio.encode_telemetry(t), -50.0, 4))
    assert m.qw == 1.0 and m.qx == -1.0
    assert m.gx == 64.0 and m.gy == -64.0 and math.isnan(m.gz)
    assert m.range_m == 0.0 and m.vz == 64.0
    t.range_m = float("nan")
    t.seq += 1                          # (the module decoder drops a duplicate)
    m = radio.decode_packet(radio.append_status(radio.encode_telemetry(t), -50.0, 4))
    assert math.isnan(m.range_m)


def test_telemetry_v2_state_and_conds_out_of_range_raise():
    for k, v in (("sup_state", 8), ("sup_state", -1), ("conds", 0x800), ("conds", -1)):
        t = _tlm_v2()
        setattr(t, k, v)
        try:
            radio.encode_telemetry(t)
        except ValueError:
            continue
        raise AssertionError("%s=%d encoded" % (k, v))


def test_patch_telemetry_rewrites_only_the_discrete_bytes():
    # a packet encoded ahead from one message and patched with a second message's
    # discrete fields is byte for byte the packet of the two messages' merge
    # (docs/protocol.md: bytes 3, 10..21 and 58 are discrete, 4..9 and 22..57 analogue)
    a = _tlm_v2()
    b = _tlm_v2()
    b.seq = 200
    b.fc_heard, b.fc_rssi_dbm, b.fc_lqi = True, -81.5, 33
    b.armed, b.kill, b.input_source, b.cmd_seq = True, True, radio.INPUT_COMPANION, 77
    b.sup_state, b.conds = 7, 0x400
    b.ev_deadman, b.ev_kill, b.ev_sensor_fault, b.ev_companion_lost, b.ev_failsafe_land = 9, 8, 7, 6, 5
    b.overruns = 42
    b.battery_v, b.z, b.qw, b.gz, b.vz = 3.3, -1.0, 0.5, -9.0, 1.0     # analogue: must not be taken
    buf = radio.encode_telemetry(a)
    radio.patch_telemetry(b, buf)
    merged = _tlm_v2()
    for k in ("seq", "fc_heard", "fc_rssi_dbm", "fc_lqi", "armed", "failsafe", "companion_active",
              "kill", "input_source", "cmd_seq", "sup_state", "conds", "ev_deadman", "ev_kill",
              "ev_sensor_fault", "ev_companion_lost", "ev_failsafe_land", "overruns"):
        setattr(merged, k, getattr(b, k))
    assert bytes(buf) == bytes(radio.encode_telemetry(merged))
    m = radio.RadioDecoder(radio.REMOTE_ADDR).decode(radio.append_status(buf, -50.0, 4))
    assert m.seq == 200 and m.kill and m.cmd_seq == 77 and m.sup_state == 7 and m.overruns == 42
    assert_close(m.battery_v, 11.1, 5e-4)
    # an out-of-range state is refused before a byte is written
    before = bytes(buf)
    b.sup_state = 8
    try:
        radio.patch_telemetry(b, buf)
    except ValueError:
        pass
    else:
        raise AssertionError("sup_state 8 patched")
    assert bytes(buf) == before


def test_telemetry_v2_decoder_ranges():
    import struct
    good = radio.append_status(radio.encode_telemetry(_tlm_v2()), -50.0, 4)
    # one float32 step beyond a bound is written as its bits: a port whose floats keep
    # fewer bits (the M4F image's 30) would round the value back onto the bound
    cases = ((14, "<B", 8), (15, "<H", 0x800), (22, "<I", 0x3F800001),
             (34, "<I", 0xBF800001), (38, "<f", float("inf")), (46, "<I", 0x42800001),
             (50, "<f", -1e-3), (54, "<f", float("-inf")))
    for off, fmt, v in cases:
        b = bytearray(good)
        struct.pack_into(fmt, b, off, v)
        d = radio.RadioDecoder()
        assert d.decode(b) is None and d.stats.get("bad_value") == 1, (off, v)
    for off, v in ((22, -1.0), (46, -64.0), (50, 64.0), (50, -0.0), (54, float("nan"))):
        b = bytearray(good)
        struct.pack_into("<f", b, off, v)
        assert radio.RadioDecoder().decode(b) is not None, (off, v)


def test_telemetry_version_1_is_bad_version():
    import struct
    v1 = struct.pack("<BBBBHhhBBBB", 13, 0x52, 0x21, 1, 11000, 0, 0, 0xD0, 1, 0, 0) + b"\xf0\x83"
    d = radio.RadioDecoder()
    assert d.decode(v1) is None and d.stats.get("bad_version") == 1
    c = bytearray(radio.append_status(radio.encode_command(_cmd()), -50.0, 4))
    c[2] = 0x12                         # a Command of version 2 (there is none)
    assert d.decode(c) is None and d.stats.get("bad_version") == 2
    c[2] = 0x31                         # no message type 3
    assert d.decode(c) is None and d.stats.get("bad_type") == 1
