"""CC1101 433 MHz packets between the remote and the flight controller
(report §5.1.2 "Remote" / "Flight Controller").

Packet engine model (CC1101 datasheet SWRS061, variable packet length mode,
CRC on, APPEND_STATUS on):

* TX FIFO (what the MCU writes): ``[length][address][payload]``, length =
  number of bytes after the length byte (address + payload), <= MAX_LEN = 61.
* On air (after preamble and sync word): ``[length][address][payload]
  [CRC15:8][CRC7:0]``; CRC-16 poly 0x8005, init 0xFFFF, MSB first over
  length, address and payload; with whitening on, all of these bytes
  including the CRC are XORed with PN9 (``to_air``).
* RX FIFO (what ``decode_packet`` takes): ``[length][address][payload]
  [RSSI][CRC_OK<<7 | LQI]``: the chip checks and strips the CRC and appends
  the two status bytes (``receive`` models that; ``append_status`` builds
  them).  RSSI: two's complement, ½ dB steps, dBm = raw/2 - 74 (raw < 128)
  else (raw - 256)/2 - 74.  LQI bits 6:0 (smaller is better).

Messages (byte tables in docs/protocol.md): Command (remote -> FC, 50 Hz;
every accepted Command is a keep-alive for the 0.5 s dead-man timer) and
Telemetry (FC -> remote, answers every 5th Command: 10 Hz).  Each message
type has its own version (low nibble of the type byte): Command 1,
Telemetry 3 (version 2 added the supervisor state and condition bits, event
counters, attitude quaternion, body rates, range and vertical speed for the
MAVLink bridge, remote_pc/mavlink_bridge.py; version 3 the board's count of
missed loop periods, ``overruns``).
"""
import struct
from protocol import crc as _crc
from protocol import fixedpoint as _fp
from protocol.common import (LinkStats, SeqTracker, NAN, rssi_to_raw, raw_to_rssi,
                             BYTES, BYTEARRAY, MEMORYVIEW, byte_view, is_byte_buffer,
                             OK, BAD_INPUT, BAD_LENGTH, BAD_VERSION,
                             BAD_TYPE, CRC, BAD_VALUE, BAD_ADDR)

MAX_LEN = 61            # [bytes] max length byte (64-byte RX FIFO incl. status)
FC_ADDR = 0x46          # address byte of packets to the flight controller ('F')
REMOTE_ADDR = 0x52      # address byte of packets to the remote ('R')
COMMAND_VERSION = 1
TELEMETRY_VERSION = 3
TYPE_COMMAND = 0x10 | COMMAND_VERSION     # payload byte 0: type (high nibble) | version
TYPE_TELEMETRY = 0x20 | TELEMETRY_VERSION
COMMAND_RATE_HZ = 50.0  # [Hz] remote -> FC command / keep-alive rate
TELEMETRY_EVERY = 5     # FC answers every 5th accepted command (10 Hz)
DEADMAN_S = 0.5         # [s] report §5.1.2: no valid command for 0.5 s -> motors off

COMMAND_LEN = 12        # length byte of a Command (address + 11 payload bytes)
TELEMETRY_LEN = 58      # length byte of a Telemetry (address + 57 payload bytes)

STICK_SCALE = 10000.0   # [LSB per 1] res 1e-4, sticks clamped to [-1, 1]
SW_SRC_COMPANION = 0x01  # Command switches byte
SW_ARM = 0x02
SW_KILL = 0x04
SW_MASK = 0x07
ST_ARMED = 0x01          # Telemetry state byte
ST_FAILSAFE = 0x02
ST_COMPANION_ACTIVE = 0x04
ST_KILL = 0x08
ST_SRC_COMPANION = 0x10
ST_MASK = 0x1F
LQI_NONE = 0x80          # Telemetry fc_lqi byte: FC has not heard the remote yet
N_SUP_STATES = 8         # Telemetry sup_state 0..7 (fc_firmware/supervisor_states.py)
CONDS_MASK = 0x07FF      # Telemetry conds: the supervisor's 11 condition bits

INPUT_STICKS = 0
INPUT_COMPANION = 1

_CMD_FMT = "<BBBBhhhhB"          # length, address, type, seq, 4 sticks, switches
# length, address, type, seq, U, I, z, rssi, lqi, state, cmd_seq (version 1 part), then
# sup_state, conds, 5 event counters, q w x y z, gyro x y z, range, vz (float32)
_TLM_FMT = "<BBBBHhhBBBBBH5B4f3fffB"
# the same layout in parts (encode_telemetry / patch_telemetry): the head up to z,
# the discrete fields (bytes 10..21), the float32 fields (bytes 22..57), and the
# version 3 overrun counter (byte 58, discrete)
_TLM_HEAD_FMT = "<BBBBHhh"
_TLM_DISCRETE_FMT = "<BBBBBH5B"
_TLM_DISCRETE_AT = 10
_TLM_FLOAT_FMT = "<4f3fff"
_TLM_FLOAT_AT = 22
_TLM_OVERRUNS_AT = 58
# float32 fields of a Telemetry: (offset in the RX FIFO bytes, bits 30..16 of the
# largest magnitude allowed (its bits 15..0 are 0), non-negative only).  A float32's
# magnitude bits compare like integers, so the range checks are integer compares.
_F32_Q = 0x3F80          # 1.0: quaternion components
_F32_64 = 0x4280         # 64.0: body rates [rad/s], range [m], vertical speed [m/s]
_TLM_F32 = ((22, _F32_Q, 0), (26, _F32_Q, 0), (30, _F32_Q, 0), (34, _F32_Q, 0),
            (38, _F32_64, 0), (42, _F32_64, 0), (46, _F32_64, 0),
            (50, _F32_64, 1), (54, _F32_64, 0))
if struct.calcsize(_TLM_FMT) != TELEMETRY_LEN + 1 or struct.calcsize(_CMD_FMT) != COMMAND_LEN + 1 or \
        struct.calcsize(_TLM_HEAD_FMT) != _TLM_DISCRETE_AT or \
        _TLM_DISCRETE_AT + struct.calcsize(_TLM_DISCRETE_FMT) != _TLM_FLOAT_AT or \
        _TLM_FLOAT_AT + struct.calcsize(_TLM_FLOAT_FMT) != _TLM_OVERRUNS_AT or \
        _TLM_OVERRUNS_AT != TELEMETRY_LEN:
    raise ImportError("protocol.radio: formats and lengths disagree")


class Command:
    """Remote -> FC.  Sticks normalised to [-1, 1], +1 = stick north / east."""

    def __init__(self):
        self.seq = 0            # [1] 0..255, +1 per packet sent
        self.alt_rate = 0.0     # [1] left stick north(+)/south(-): climb rate demand
        self.yaw_rate = 0.0     # [1] left stick east(+)/west(-): yaw-rate demand
        self.pitch = 0.0        # [1] right stick north(+)/south(-)
        self.roll = 0.0         # [1] right stick east(+)/west(-)
        self.input_source = INPUT_STICKS  # INPUT_STICKS or INPUT_COMPANION
        self.arm = False        # arm switch
        self.kill = False       # kill (left stick pulled south, decided on the remote)
        self.rssi_dbm = NAN     # [dBm] set by the decoder: level the packet arrived at
        self.lqi = 0            # [1] set by the decoder: LQI (0..127, smaller is better)


class Telemetry:
    """FC -> remote."""

    def __init__(self):
        self.seq = 0            # [1] 0..255
        self.battery_v = 0.0    # [V] U on the display
        self.battery_a = 0.0    # [A] I on the display
        self.z = 0.0            # [m] altitude estimate, world z up
        self.fc_heard = False   # the FC has heard the remote (fc_rssi/fc_lqi valid)
        self.fc_rssi_dbm = NAN  # [dBm] RSSI at which the FC last heard the remote
        self.fc_lqi = 0         # [1] LQI at which the FC last heard the remote
        self.armed = False
        self.failsafe = False
        self.companion_active = False
        self.kill = False
        self.input_source = INPUT_STICKS  # the switch position the FC last received
        self.cmd_seq = 0        # [1] seq of the last Command the FC accepted
        # version 2 (the MAVLink bridge's fields; float32 on the wire, NaN = unknown)
        self.sup_state = 0      # [1] supervisor state 0..7 (supervisor_states.STATE_NAMES)
        self.conds = 0          # [1] supervisor condition bits (supervisor_states.C_*), 11 bits
        self.ev_deadman = 0     # [1] supervisor event counters, each modulo 256
        self.ev_kill = 0
        self.ev_sensor_fault = 0
        self.ev_companion_lost = 0
        self.ev_failsafe_land = 0
        # version 3: the FC board's missed loop periods (Board.overruns), modulo 256
        self.overruns = 0
        self.qw = 1.0           # [1] attitude, Hamilton, body (x fwd, y left, z up) -> world ENU
        self.qx = 0.0           #     each component saturated to [-1, 1]
        self.qy = 0.0
        self.qz = 0.0
        self.gx = 0.0           # [rad/s] bias-corrected body rates, saturated to +-64
        self.gy = 0.0
        self.gz = 0.0
        self.range_m = NAN      # [m] last valid ultrasonic range, 0 .. 64
        self.vz = 0.0           # [m/s] vertical velocity estimate, world z up, +-64
        self.rssi_dbm = NAN     # [dBm] set by the decoder (level at the remote)
        self.lqi = 0            # [1] set by the decoder


def _stick(x):
    c = _fp.unit(x, -10000)
    if c == -32768 or x - x != 0.0:
        raise ValueError("stick value must be finite")
    return c


def encode_command(msg, buf=None):
    """TX FIFO bytes ``[12][FC_ADDR][payload]`` of a Command into ``buf``
    (>= 13 bytes; new bytearray(13) if None); returns buf.  Sticks saturate
    at +-1; NaN/inf raise ValueError."""
    if buf is None:
        buf = bytearray(COMMAND_LEN + 1)
    sw = 0
    if msg.input_source == INPUT_COMPANION:
        sw |= SW_SRC_COMPANION
    if msg.arm:
        sw |= SW_ARM
    if msg.kill:
        sw |= SW_KILL
    struct.pack_into(_CMD_FMT, buf, 0, COMMAND_LEN, FC_ADDR, TYPE_COMMAND,
                     msg.seq & 0xFF, _stick(msg.alt_rate), _stick(msg.yaw_rate),
                     _stick(msg.pitch), _stick(msg.roll), sw)
    return buf


def encode_telemetry(msg, buf=None):
    """TX FIFO bytes ``[58][REMOTE_ADDR][payload]`` of a Telemetry into
    ``buf`` (>= 59 bytes; new if None); returns buf.  Finite out-of-range
    values saturate (fixed-point and float32 fields alike); NaN is sent as
    the invalid code / as NaN (decoded as NaN).  ``sup_state`` outside 0..7
    or ``conds`` outside 11 bits raise ValueError (never wrapped); the event
    counters are sent modulo 256.

    Speed (the FC encodes one every 40th tick): the float32 fields are
    saturated inline and packed by struct itself -- no call per field.  The
    discrete fields are written by ``patch_telemetry`` (the FC encodes the
    analogue part ahead, on a quiet tick, and patches only those bytes on the
    tick the packet goes: docs/firmware.md "Telemetry ahead")."""
    if buf is None:
        buf = bytearray(TELEMETRY_LEN + 1)
    # saturation without calls: NaN fails both comparisons and is sent as NaN
    qw = msg.qw
    qw = -1.0 if qw < -1.0 else (1.0 if qw > 1.0 else qw)
    qx = msg.qx
    qx = -1.0 if qx < -1.0 else (1.0 if qx > 1.0 else qx)
    qy = msg.qy
    qy = -1.0 if qy < -1.0 else (1.0 if qy > 1.0 else qy)
    qz = msg.qz
    qz = -1.0 if qz < -1.0 else (1.0 if qz > 1.0 else qz)
    gx = msg.gx
    gx = -64.0 if gx < -64.0 else (64.0 if gx > 64.0 else gx)
    gy = msg.gy
    gy = -64.0 if gy < -64.0 else (64.0 if gy > 64.0 else gy)
    gz = msg.gz
    gz = -64.0 if gz < -64.0 else (64.0 if gz > 64.0 else gz)
    r = msg.range_m
    r = 0.0 if r < 0.0 else (64.0 if r > 64.0 else r)
    vz = msg.vz
    vz = -64.0 if vz < -64.0 else (64.0 if vz > 64.0 else vz)
    patch_telemetry(msg, buf)     # validates first: a bad sup_state/conds writes nothing
    struct.pack_into(_TLM_HEAD_FMT, buf, 0, TELEMETRY_LEN, REMOTE_ADDR, TYPE_TELEMETRY,
                     msg.seq & 0xFF,
                     _fp.u16(msg.battery_v, 1000.0),
                     _fp.i16(msg.battery_a, 100.0),
                     _fp.i16(msg.z, 1000.0))
    struct.pack_into(_TLM_FLOAT_FMT, buf, _TLM_FLOAT_AT, qw, qx, qy, qz, gx, gy, gz, r, vz)
    return buf


def patch_telemetry(msg, buf):
    """Rewrite the discrete fields of the Telemetry encoded in ``buf`` from
    ``msg``: ``seq`` (byte 3), bytes 10..21 (the FC's RSSI and LQI of the
    remote, the state bits, ``cmd_seq``, ``sup_state``, ``conds``, the five
    event counters) and byte 58 (``overruns``, modulo 256).  The analogue fields (battery, z, attitude, rates, range,
    vz) keep what ``encode_telemetry`` wrote.  Same checks as
    ``encode_telemetry`` (ValueError before anything is written); returns buf."""
    ss = msg.sup_state
    cd = msg.conds
    if not (0 <= ss < N_SUP_STATES and 0 <= cd <= CONDS_MASK):
        raise ValueError("sup_state must be 0..7 and conds 11 bits")
    st = 0
    if msg.armed:
        st |= ST_ARMED
    if msg.failsafe:
        st |= ST_FAILSAFE
    if msg.companion_active:
        st |= ST_COMPANION_ACTIVE
    if msg.kill:
        st |= ST_KILL
    if msg.input_source == INPUT_COMPANION:
        st |= ST_SRC_COMPANION
    if msg.fc_heard:
        rssi = rssi_to_raw(msg.fc_rssi_dbm)
        lqi = msg.fc_lqi & 0x7F
    else:
        rssi = 0x80
        lqi = LQI_NONE
    buf[3] = msg.seq & 0xFF
    struct.pack_into(_TLM_DISCRETE_FMT, buf, _TLM_DISCRETE_AT, rssi, lqi, st, msg.cmd_seq & 0xFF,
                     ss, cd, msg.ev_deadman & 0xFF, msg.ev_kill & 0xFF,
                     msg.ev_sensor_fault & 0xFF, msg.ev_companion_lost & 0xFF,
                     msg.ev_failsafe_land & 0xFF)
    buf[_TLM_OVERRUNS_AT] = msg.overruns & 0xFF
    return buf


def to_air(pkt, whitening=False):
    """On-air bytes of the TX FIFO contents ``pkt`` (length byte first):
    ``[length][address][payload][CRC hi][CRC lo]``, PN9-whitened if asked."""
    n = pkt[0] + 1
    if n > MAX_LEN + 1 or len(pkt) < n:
        raise ValueError("bad packet length")
    out = bytearray(n + 2)
    for i in range(n):
        out[i] = pkt[i]
    c = _crc.crc_cc1101_fast(out, 0, n)
    out[n] = c >> 8
    out[n + 1] = c & 0xFF
    if whitening:
        _crc.whiten(out)
    return bytes(out)


def status_bytes(rssi_dbm, lqi, crc_ok):
    """The two CC1101 status bytes (RSSI raw, CRC_OK<<7 | LQI) as a tuple."""
    return rssi_to_raw(rssi_dbm), (0x80 if crc_ok else 0) | (int(lqi) & 0x7F)


def append_status(pkt, rssi_dbm, lqi, crc_ok=True):
    """RX FIFO contents: the packet ``pkt`` ([length][address][payload], no
    CRC) followed by the two status bytes; returns a new bytearray."""
    n = pkt[0] + 1
    out = bytearray(n + 2)
    for i in range(n):
        out[i] = pkt[i]
    out[n], out[n + 1] = status_bytes(rssi_dbm, lqi, crc_ok)
    return out


def receive(air, rssi_dbm=-60.0, lqi=10, whitening=False, max_len=MAX_LEN,
            autoflush=False, addr=None):
    """Model of the CC1101 RX path: on-air bytes (as ``to_air`` makes them,
    possibly corrupted) -> RX FIFO contents with status bytes, or None when
    the chip keeps nothing (length byte > max_len or 0, packet truncated,
    address filter ``addr`` mismatch, CRC error with ``autoflush``)."""
    a = bytearray(air)
    if len(a) < 1:
        return None
    if whitening:
        _crc.whiten(a, 0, min(len(a), _crc.PN9_LEN))
    n = a[0] + 1
    if a[0] == 0 or a[0] > max_len or len(a) < n + 2:
        return None
    if addr is not None and a[1] != addr:
        return None
    c = _crc.crc_cc1101_fast(a, 0, n)
    ok = a[n] == (c >> 8) and a[n + 1] == (c & 0xFF)
    if autoflush and not ok:
        return None
    return append_status(a, rssi_dbm, lqi, ok)


class RadioDecoder:
    """Decoder of RX FIFO packets with its own counters (``stats``), one
    sequence tracker per message type and preallocated messages
    (``command``, ``telemetry``).  ``my_addr`` FC_ADDR: accept only Commands
    (the FC); REMOTE_ADDR: only Telemetry (the remote); None: both."""

    def __init__(self, my_addr=None):
        self.my_addr = my_addr
        self.stats = LinkStats()
        self.seq_command = SeqTracker()
        self.seq_telemetry = SeqTracker()
        self.command = Command()
        self.telemetry = Telemetry()

    def check(self, buf):
        """Framing, value-code and sequence checks of an RX FIFO packet;
        counts rejections; returns OK or the cause.  Heap-free.  Only a
        bytes, bytearray or memoryview of bytes is looked at; any other
        object is BAD_INPUT (never raises)."""
        try:
            t = type(buf)
            if t is BYTEARRAY or t is BYTES or (t is MEMORYVIEW and byte_view(buf)):
                r = self._check(buf)
            else:
                r = BAD_INPUT
        except Exception:
            r = BAD_INPUT
        if r != OK:
            self.stats.reject(r)
        return r

    def _check(self, buf):
        nb = len(buf)
        if nb < 5:
            return BAD_LENGTH
        ln = buf[0]
        if ln > MAX_LEN or nb != ln + 3:
            return BAD_LENGTH
        if not (buf[nb - 1] & 0x80):
            return CRC
        t = buf[2]
        if t == TYPE_COMMAND:
            if ln != COMMAND_LEN:
                return BAD_LENGTH
            if buf[1] != FC_ADDR or (self.my_addr is not None and self.my_addr != FC_ADDR):
                return BAD_ADDR
            if buf[12] & ~SW_MASK:
                return BAD_VALUE
            for k in (4, 6, 8, 10):
                v = buf[k] | (buf[k + 1] << 8)
                if 10000 < v < 55536:       # |code| > 10000 as i16
                    return BAD_VALUE
            return self.seq_command.check(buf[3], self.stats)
        if t == TYPE_TELEMETRY:
            if ln != TELEMETRY_LEN:
                return BAD_LENGTH
            if buf[1] != REMOTE_ADDR or (self.my_addr is not None and self.my_addr != REMOTE_ADDR):
                return BAD_ADDR
            if buf[12] & ~ST_MASK:
                return BAD_VALUE
            if buf[11] & 0x80:          # "not heard": LQI_NONE with the RSSI byte 0x80
                if buf[11] != LQI_NONE or buf[10] != 0x80:
                    return BAD_VALUE
            if buf[14] >= N_SUP_STATES or buf[16] & 0xF8:   # state 0..7, conds 11 bits
                return BAD_VALUE
            for off, top, nonneg in _TLM_F32:
                # float32 LE: hi = sign-less bits 30..16, lo = bits 15..0 (small ints)
                hi = ((buf[off + 3] & 0x7F) << 8) | buf[off + 2]
                lo = (buf[off + 1] << 8) | buf[off]
                if hi > 0x7F80 or (hi == 0x7F80 and lo):
                    continue            # NaN: "unknown"
                if hi > top or (hi == top and lo):
                    return BAD_VALUE    # beyond the range, or +-inf
                if nonneg and buf[off + 3] & 0x80 and (hi or lo):
                    return BAD_VALUE    # negative
            return self.seq_telemetry.check(buf[3], self.stats)
        if (t >> 4) == 1 or (t >> 4) == 2:
            return BAD_VERSION          # a Command / Telemetry of another version
        return BAD_TYPE

    def decode(self, buf, out=None):
        """Command or Telemetry from an RX FIFO packet (filled into ``out``
        if given and of the right class, else into the preallocated one), or
        None if rejected.  Never raises."""
        if self.check(buf) != OK:
            return None
        nb = len(buf)
        rssi = raw_to_rssi(buf[nb - 2])
        lqi = buf[nb - 1] & 0x7F
        if buf[2] == TYPE_COMMAND:
            # (_CMD_FMT) read byte by byte: small-int arithmetic builds no tuple, so the
            # flight controller's command decode allocates nothing on a float32 board
            # whose floats live in the object word
            m = out if isinstance(out, Command) else self.command
            m.seq = buf[3]
            v = buf[4] | (buf[5] << 8)
            m.alt_rate = (v - 65536 if v & 0x8000 else v) / 10000.0
            v = buf[6] | (buf[7] << 8)
            m.yaw_rate = (v - 65536 if v & 0x8000 else v) / 10000.0
            v = buf[8] | (buf[9] << 8)
            m.pitch = (v - 65536 if v & 0x8000 else v) / 10000.0
            v = buf[10] | (buf[11] << 8)
            m.roll = (v - 65536 if v & 0x8000 else v) / 10000.0
            sw = buf[12]
            m.input_source = INPUT_COMPANION if sw & SW_SRC_COMPANION else INPUT_STICKS
            m.arm = (sw & SW_ARM) != 0
            m.kill = (sw & SW_KILL) != 0
        else:
            m = out if isinstance(out, Telemetry) else self.telemetry
            v = struct.unpack_from(_TLM_FMT, buf, 0)
            m.seq = v[3]
            m.battery_v = _fp.dec_u16(v[4], 1000.0)
            m.battery_a = _fp.dec_i16(v[5], 100.0)
            m.z = _fp.dec_i16(v[6], 1000.0)
            if v[8] == LQI_NONE:
                m.fc_heard = False
                m.fc_rssi_dbm = NAN
                m.fc_lqi = 0
            else:
                m.fc_heard = True
                m.fc_rssi_dbm = raw_to_rssi(v[7])
                m.fc_lqi = v[8]
            st = v[9]
            m.armed = (st & ST_ARMED) != 0
            m.failsafe = (st & ST_FAILSAFE) != 0
            m.companion_active = (st & ST_COMPANION_ACTIVE) != 0
            m.kill = (st & ST_KILL) != 0
            m.input_source = INPUT_COMPANION if st & ST_SRC_COMPANION else INPUT_STICKS
            m.cmd_seq = v[10]
            m.sup_state = v[11]
            m.conds = v[12]
            m.ev_deadman = v[13]
            m.ev_kill = v[14]
            m.ev_sensor_fault = v[15]
            m.ev_companion_lost = v[16]
            m.ev_failsafe_land = v[17]
            m.qw = v[18]
            m.qx = v[19]
            m.qy = v[20]
            m.qz = v[21]
            m.gx = v[22]
            m.gy = v[23]
            m.gz = v[24]
            m.range_m = v[25]
            m.vz = v[26]
            m.overruns = v[27]
        m.rssi_dbm = rssi
        m.lqi = lqi
        self.stats.ok += 1
        return m


DECODER = RadioDecoder()


def decode_packet(buf):
    """Decode one RX FIFO packet (with its two status bytes) with the module
    decoder (counters in ``DECODER.stats``); returns a new Command or
    Telemetry, or None if rejected.  Never raises."""
    m = DECODER.decode(buf)
    if m is None:
        return None
    out = Command() if isinstance(m, Command) else Telemetry()
    for k in m.__dict__:
        v = getattr(m, k)
        setattr(out, k, v)
    return out


def decode_air(air, rssi_dbm=-60.0, lqi=10, whitening=False, decoder=None):
    """``receive`` + decode: on-air bytes -> message or None (a packet the
    chip drops is counted as BAD_LENGTH, an object that is not a byte
    buffer as BAD_INPUT, in the decoder's stats).  Never raises."""
    d = DECODER if decoder is None else decoder
    if not is_byte_buffer(air):
        d.stats.reject(BAD_INPUT)
        return None
    fifo = receive(air, rssi_dbm, lqi, whitening)
    if fifo is None:
        d.stats.reject(BAD_LENGTH)
        return None
    m = d.decode(fifo)
    if m is None or decoder is not None:
        return m
    out = Command() if isinstance(m, Command) else Telemetry()
    for k in m.__dict__:
        setattr(out, k, getattr(m, k))
    return out
