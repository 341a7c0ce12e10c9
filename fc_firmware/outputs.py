"""What the flight controller says about itself, from one place: the SPI UP
frame to the companion (every tick), the telemetry packet to the remote (after
every TELEMETRY_EVERY-th accepted command), the supervisor's status bits, and
the debug values the simulator logs.

Every function reads a FlightController ``fc`` and writes into preallocated
buffers; nothing here decides anything.
"""
from mculib.compat import const, FLOAT_MAX, FLOAT_MIN
from fc_firmware.supervisor import SRC_COMPANION
from fc_firmware.supervisor_states import (S_FAILSAFE_CUT, S_FAILSAFE_LAND, S_FLYING,
                                           S_KILLED, C_LINK_LOST, C_SENSOR_FAULT)
from protocol import radio
from protocol import spi
from protocol.common import CRC

# ---- supervisor status bits (``status_flags``; the "flags" log column) ------------
F_MOTORS = const(0x01)
F_FLYING = const(0x02)
F_LINK_LOST = const(0x04)
F_KILLED = const(0x08)
F_SENSOR_FAULT = const(0x10)
F_COMPANION = const(0x20)
F_COMPANION_LOST = const(0x40)
F_FAILSAFE = const(0x80)       # failsafe_cut or failsafe_land

# speed aliases: the UP frame is packed every tick (one global lookup each)
_pack_up = spi.pack_up
_UF_ARMED = spi.UF_ARMED
_UF_FAILSAFE = spi.UF_FAILSAFE
_UF_RANGE_VALID = spi.UF_RANGE_VALID
_UF_SRC_COMPANION = spi.UF_SRC_COMPANION
_UF_COMPANION_ACTIVE = spi.UF_COMPANION_ACTIVE
_UF_RADIO_OK = spi.UF_RADIO_OK
_UF_KILL = spi.UF_KILL
_INPUT_COMPANION = spi.INPUT_COMPANION

# Names of debug_values(fc), in order (the simulator's log columns).
DEBUG_FIELDS = ("q_w", "q_x", "q_y", "q_z", "z_est", "vz_est", "acc_bias_est",
                "z_sp", "ax_sp", "ay_sp", "yaw_rate_sp",
                "gyro_bias_x", "gyro_bias_y", "gyro_bias_z", "thrust_n",
                "state", "source", "bias_settled", "range_accepted", "kf_rejected",
                "kf_steps", "radio_rx_ok", "radio_rx_bad", "spi_rx_ok", "spi_rx_bad",
                "flags", "radio_crc_rejects", "spi_crc_rejects", "events_total")


def status_flags(sup):
    """The supervisor's status bits (F_*)."""
    f = 0
    s = sup.state
    if sup.motors_enabled:
        f |= F_MOTORS
    if s == S_FLYING or s == S_FAILSAFE_LAND:
        f |= F_FLYING
    if sup.conds & C_LINK_LOST:
        f |= F_LINK_LOST
    if s == S_KILLED:
        f |= F_KILLED
    if sup.conds & C_SENSOR_FAULT:
        f |= F_SENSOR_FAULT
    if sup.source == SRC_COMPANION:
        f |= F_COMPANION
    if sup.companion_lost:
        f |= F_COMPANION_LOST
    if s == S_FAILSAFE_CUT or s == S_FAILSAFE_LAND:
        f |= F_FAILSAFE
    return f


def encode_up(fc, now_us, ax, ay, az, gx, gy, gz, range_m):
    """The tick's SPI UP frame into ``fc.spi_tx`` (protocol.spi.pack_up: the
    bytes encode_up of an UpMsg filled from this state would give).  The range
    field keeps the last valid reading; UF_RANGE_VALID says it is new."""
    sup = fc.sup
    seq = (fc.up_seq + 1) & 0xFF
    fc.up_seq = seq
    st = sup.state
    c = fc.cmd
    f = 0
    if sup.motors_enabled:
        f |= _UF_ARMED
    if st == S_FAILSAFE_CUT or st == S_FAILSAFE_LAND:
        f |= _UF_FAILSAFE
    if range_m is not None and FLOAT_MIN <= range_m <= FLOAT_MAX:
        fc.up_range = range_m
        f |= _UF_RANGE_VALID
    if c.input_source == _INPUT_COMPANION:
        f |= _UF_SRC_COMPANION
    if sup.source == SRC_COMPANION:
        f |= _UF_COMPANION_ACTIVE
    if fc.heard and not (sup.conds & C_LINK_LOST):
        f |= _UF_RADIO_OK
    if st == S_KILLED:
        f |= _UF_KILL
    a = fc.aobs.alpha
    q = fc.att.q
    kf = fc.kf
    m = fc.motors
    _pack_up(fc.spi_tx, seq, f, now_us, ax, ay, az, gx, gy, gz, a[0], a[1], a[2],
             fc.up_range, q[0], q[1], q[2], q[3], kf.altitude, kf.velocity,
             fc.battery_v, fc.battery_a, c.alt_rate, c.yaw_rate, c.pitch, c.roll,
             m[0], m[1], m[2], m[3], fc.radio_rx_ok, fc.radio_rx_bad, fc.spi_rx_bad)


def _fill_analogue(fc, t):
    """The measured / estimated fields: battery, altitude, attitude, rates,
    range, vertical speed."""
    t.battery_v = fc.battery_v
    t.battery_a = fc.battery_a
    t.z = fc.kf.altitude
    q = fc.att.q
    t.qw = q[0]
    t.qx = q[1]
    t.qy = q[2]
    t.qz = q[3]
    g = fc._gyro
    t.gx = g[0]
    t.gy = g[1]
    t.gz = g[2]
    t.range_m = fc.up_range
    t.vz = fc.kf.velocity


def _fill_discrete(fc, t):
    """The link, state and event fields (not ``seq``)."""
    sup = fc.sup
    t.fc_heard = fc.heard
    t.fc_rssi_dbm = fc.last_rssi_dbm
    t.fc_lqi = fc.last_lqi
    t.armed = sup.motors_enabled
    st = sup.state
    t.failsafe = st == S_FAILSAFE_CUT or st == S_FAILSAFE_LAND
    t.companion_active = sup.source == SRC_COMPANION
    t.kill = st == S_KILLED
    t.input_source = fc.cmd.input_source
    t.cmd_seq = fc.cmd.seq
    # telemetry version 2 (the MAVLink bridge): supervisor state, conditions and
    # event counters (modulo 256)
    t.sup_state = st
    t.conds = sup.conds
    ev = sup.counts
    t.ev_deadman = ev[0]            # supervisor.EV_DEADMAN .. EV_FAILSAFE_LAND
    t.ev_kill = ev[1]
    t.ev_sensor_fault = ev[2]
    t.ev_companion_lost = ev[3]
    t.ev_failsafe_land = ev[4]
    # telemetry version 3: the board's missed loop periods (fc_firmware/board/mcu.py)
    t.overruns = fc.overruns


def prebuild_telemetry(fc):
    """A quiet tick before the packet is due: encode the whole packet now into
    fc's buffer (the analogue fields of this tick); ``telemetry_packet`` then
    rewrites only its discrete bytes (docs/firmware.md "Telemetry ahead")."""
    t = fc.tlm
    _fill_analogue(fc, t)
    _fill_discrete(fc, t)
    radio.encode_telemetry(t, fc.tlm_buf)
    fc.tlm_ready = True


def telemetry_packet(fc):
    """The TX-FIFO bytes of this tick's telemetry packet (into fc's buffer):
    the next ``seq`` and this tick's discrete fields; the analogue fields from
    the last ``prebuild_telemetry`` if one is pending, else from this tick."""
    t = fc.tlm
    fc.tlm_seq = (fc.tlm_seq + 1) & 0xFF
    t.seq = fc.tlm_seq
    _fill_discrete(fc, t)
    if fc.tlm_ready:
        fc.tlm_ready = False
        return radio.patch_telemetry(t, fc.tlm_buf)
    _fill_analogue(fc, t)
    return radio.encode_telemetry(t, fc.tlm_buf)


def debug_values(fc):
    """Firmware internals for logging (DEBUG_FIELDS order), all as floats.
    Host/debug use only: allocates a tuple."""
    q = fc.att.q
    kf = fc.kf
    b = fc.bias.bias
    sup = fc.sup
    sp = fc.sp
    return (q[0], q[1], q[2], q[3], kf.altitude, kf.velocity, kf.bias,
            sp.z_sp, sp.ax_sp, sp.ay_sp, sp.yaw_rate_sp,
            b[0], b[1], b[2], fc.thrust_n,
            float(sup.state), float(sup.source), 1.0 if fc.bias.settled else 0.0,
            1.0 if fc.range_accepted else 0.0, float(kf.rejected),
            float(kf.step_detections), float(fc.radio_rx_ok), float(fc.radio_rx_bad),
            float(fc.spi_rx_ok), float(fc.spi_rx_bad), float(status_flags(sup)),
            float(fc.radio_dec.stats.counts[CRC]), float(fc.spi_dec.stats.counts[CRC]),
            float(len(sup.events) + sup.events_dropped))
