"""``fc-remote mavlink PORT``: the remote's serial link as a MAVLink 2 vehicle.

    ser = link.open_port("/dev/ttyACM0", timeout=0.01)     # or the pty of `fc-remote emulate`
    mav = open_mavlink("udpout:127.0.0.1:14550")           # where QGroundControl listens
    b = Bridge(link.RemoteLink(ser), mav)
    b.run(duration=None)                                    # Ctrl-C / stop event ends it

Everything MAVLink -- message definitions, framing, CRCs, the UDP socket -- is
pymavlink's (``mavutil``, dialect ``common``, wire protocol 2.0); this module
only maps fields.  Byte-level remote side: protocol/serial_link.py.  The
mapping, the frames and every decision are in docs/pc_tool.md ("MAVLink").

Vehicle -> ground station (system ``sysid``, component 1 = autopilot):
  HEARTBEAT 1 Hz     quadrotor, generic autopilot, SAFETY_ARMED from the FC's
                     ``armed`` bit, custom_mode = supervisor state (0..7, bit 8 =
                     companion in control), system_status from the state
  SYS_STATUS 1 Hz    battery V / A, sensors present / enabled / healthy from the
                     supervisor's condition bits, telemetry loss
  BATTERY_STATUS 1 Hz, RADIO_STATUS 1 Hz (RSSI and LQI of both ends)
  per telemetry packet (10 Hz): ATTITUDE (NED / FRD), DISTANCE_SENSOR
                     (ultrasound, downward), ALTITUDE, VFR_HUD
  RC_CHANNELS 10 Hz  what the remote transmits (its echoed Command)
  STATUSTEXT         supervisor events (dead-man, kill, sensor fault, companion
                     lost, failsafe landing), the FC's missed loop periods
                     (telemetry version 3), state changes, arming refused with
                     the supervisor's reason, ground station lost
Ground station -> vehicle:
  MANUAL_CONTROL     -> StickOverride (what ``fc-remote send sticks`` sends), 0.5 s
                        timeout, only while that ground station's HEARTBEAT is fresh
  COMMAND_LONG       COMPONENT_ARM_DISARM through SetArm (remote keeps its
                     authority: its switch must be on), COMMAND_ACK with the
                     supervisor's reason on refusal; REQUEST_MESSAGE /
                     REQUEST_AUTOPILOT_CAPABILITIES for AUTOPILOT_VERSION
  PARAM_REQUEST_LIST / _READ / PARAM_SET -> ParamRead / ParamWrite over the
                     remote's table (radio_remote/param_table.py), ranges enforced
Safety: nothing that moves, arms, disarms or re-tunes the drone is sent
unless a ground station asked for it; no HEARTBEAT for GCS_TIMEOUT_S (3 s)
releases the stick override (the hand-held sticks fly again).
"""
import math
import os
import re
import sys
import time

os.environ["MAVLINK20"] = "1"           # before pymavlink is imported: wire protocol 2.0
from pymavlink import mavutil           # noqa: E402

mavutil.set_dialect("common")
MAV = mavutil.mavlink

from fc_firmware import supervisor_states        # noqa: E402
from protocol import radio                       # noqa: E402
from protocol import serial_link                # noqa: E402
from radio_remote import param_table            # noqa: E402
from remote_pc import commands             # noqa: E402
from remote_pc import health as pc_health               # noqa: E402
from remote_pc import link as pc_link                 # noqa: E402

DEFAULT_URL = "udpout:127.0.0.1:14550"   # QGroundControl's default UDP port
GCS_TIMEOUT_S = 3.0          # [s] no HEARTBEAT from a ground station -> it is lost
OVERRIDE_TIMEOUT_S = 0.5     # [s] StickOverride timeout: the remote drops it by itself after this
OVERRIDE_MIN_PERIOD_S = 0.02  # [s] at most one StickOverride per Command period (50 Hz)
HEARTBEAT_PERIOD_S = 1.0     # [s] HEARTBEAT, SYS_STATUS, BATTERY_STATUS, RADIO_STATUS
RC_PERIOD_S = 0.1            # [s] RC_CHANNELS
TELEMETRY_STALE_S = 1.5      # [s] no telemetry for this long: the drone's data are stale
ANSWER_TIMEOUT_S = 1.0       # [s] the remote's answer to SetArm / ParamRead / ParamWrite
ARM_TIMEOUT_S = 1.5          # [s] for the FC to show the arm / disarm in its telemetry
FORCE_MAGIC = 21196          # COMPONENT_ARM_DISARM param2: force (MAVLink convention)
RANGE_MIN_CM = 2             # Parallax PING: 2 cm .. 3 m
RANGE_MAX_CM = 300

_URL = re.compile(r"(udpout|udpin|udp|tcpin|tcp):([A-Za-z0-9.\-]+|\[[0-9a-fA-F:]+\]):([0-9]{1,5})\Z")

STATE_TEXT = {supervisor_states.S_DISARMED: "disarmed", supervisor_states.S_READY: "ready", supervisor_states.S_ARMED: "armed",
              supervisor_states.S_FLYING: "flying", supervisor_states.S_LANDED: "landed", supervisor_states.S_FAILSAFE_LAND: "failsafe landing",
              supervisor_states.S_FAILSAFE_CUT: "failsafe: motors cut", supervisor_states.S_KILLED: "killed"}
# what a condition bit means when it stands in the way of arming (docs/supervisor.md)
COND_REASON = {supervisor_states.C_KILL: "kill active",
               supervisor_states.C_LINK_LOST: "no radio link (dead-man)",
               supervisor_states.C_SENSOR_FAULT: "IMU fault",
               supervisor_states.C_BAD_SAMPLE: "bad IMU sample",
               supervisor_states.C_BIAS_SETTLED: "gyro bias not settled: keep still",
               supervisor_states.C_STICK_LOW: "altitude stick above centre"}
# supervisor events in the telemetry counters: (attribute, severity, text)
EVENTS = (("ev_deadman", MAV.MAV_SEVERITY_CRITICAL, "Dead-man: no command for 0.5 s, motors off"),
          ("ev_kill", MAV.MAV_SEVERITY_ALERT, "Kill: motors off"),
          ("ev_sensor_fault", MAV.MAV_SEVERITY_CRITICAL, "IMU fault: motors cut"),
          ("ev_companion_lost", MAV.MAV_SEVERITY_WARNING, "Companion lost: back to the sticks"),
          ("ev_failsafe_land", MAV.MAV_SEVERITY_CRITICAL, "Radio lost in flight: failsafe landing"),
          # telemetry version 3: the FC board's missed loop periods (modulo 256 like the events)
          ("overruns", MAV.MAV_SEVERITY_WARNING, "FC loop late: a 2.5 ms period was missed"))
_MOTORS_ON = (supervisor_states.S_ARMED, supervisor_states.S_FLYING, supervisor_states.S_LANDED, supervisor_states.S_FAILSAFE_LAND)
_IN_AIR = (supervisor_states.S_FLYING, supervisor_states.S_FAILSAFE_LAND)

# SYS_STATUS sensor bits this vehicle has
SENSORS = {"gyro": MAV.MAV_SYS_STATUS_SENSOR_3D_GYRO, "accel": MAV.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
           "range": MAV.MAV_SYS_STATUS_SENSOR_LASER_POSITION,     # the only range-finder bit
           "vision": MAV.MAV_SYS_STATUS_SENSOR_VISION_POSITION,   # the companion's odometry
           "motors": MAV.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,
           "rc": MAV.MAV_SYS_STATUS_SENSOR_RC_RECEIVER,          # the remote's Commands (dead-man)
           "ahrs": MAV.MAV_SYS_STATUS_AHRS, "battery": MAV.MAV_SYS_STATUS_SENSOR_BATTERY}


# ---- pure mappings (tested against independent references) -------------------------
def ned_euler(qw, qx, qy, qz):
    """(roll, pitch, yaw) [rad] in MAVLink's frames (body x forward, y right, z down;
    world north-east-down; yaw clockwise from north, in (-pi, pi]) of the FC's
    quaternion (Hamilton, body x forward / y left / z up -> world east-north-up).

    R_ned_frd = T R_enu_flu F with T = [[0,1,0],[1,0,0],[0,0,-1]] (ENU -> NED) and
    F = diag(1, -1, -1) (FRD -> FLU); then Z-Y-X Euler angles of R_ned_frd."""
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r10 = 2.0 * (qx * qy + qw * qz)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    # R_ned_frd = [[r10, -r11, -r12], [r00, -r01, -r02], [-r20, r21, r22]]
    roll = math.atan2(r21, r22)
    pitch = math.asin(max(-1.0, min(1.0, r20)))
    yaw = math.atan2(r00, r10)
    return roll, pitch, yaw


def frd_rates(gx, gy, gz):
    """Body rates [rad/s] FLU -> FRD (roll rate, pitch rate, yaw rate)."""
    return gx, -gy, -gz


def heading_deg(yaw):
    """VFR_HUD heading [deg] 0..359 from a NED yaw [rad]."""
    return int(round(math.degrees(yaw))) % 360


def manual_to_sticks(x, y, z, r, z_mode="positive"):
    """MANUAL_CONTROL axes -> the remote's sticks (alt_rate, yaw_rate, pitch, roll) in [-1, 1].

    x pitch (+ forward) -> right stick north; y roll (+ right) -> right stick east;
    r yaw (+ clockwise) -> left stick east; z thrust: ``positive`` 0..1000 with 500 =
    centre (hold altitude; the PX4 / QGroundControl convention), ``signed``
    -1000..1000 with 0 = centre.  INT16_MAX (axis invalid) -> centred."""
    def unit(v, scale, off=0.0):
        if v == 32767:
            return 0.0
        u = (v - off) / scale
        return -1.0 if u < -1.0 else (1.0 if u > 1.0 else float(u))
    alt = unit(z, 500.0, 500.0) if z_mode == "positive" else unit(z, 1000.0)
    return alt, unit(r, 1000.0), unit(x, 1000.0), unit(y, 1000.0)


def rssi_byte(dbm):
    """RADIO_STATUS rssi: dBm as a two's-complement int8 (QGroundControl reads it so for
    radios other than SiK), 255 = unknown."""
    if dbm != dbm:
        return 255
    v = int(round(dbm))
    v = -127 if v < -127 else (-1 if v > -1 else v)
    return v & 0xFF


def arm_blockers(state, conds):
    """Condition bits that keep the supervisor from reaching ``armed`` from ``state``
    (read from its own table, fc_firmware/supervisor_states.TABLE: the required bits
    missing and the forbidden bits set on the way there).  The arm switch is left
    out: the bridge switches it itself (SetArm)."""
    if state in _MOTORS_ON:
        return 0
    path = {supervisor_states.S_KILLED: (supervisor_states.S_DISARMED, supervisor_states.S_READY, supervisor_states.S_ARMED),
            supervisor_states.S_FAILSAFE_CUT: (supervisor_states.S_DISARMED, supervisor_states.S_READY, supervisor_states.S_ARMED),
            supervisor_states.S_DISARMED: (supervisor_states.S_READY, supervisor_states.S_ARMED), supervisor_states.S_READY: (supervisor_states.S_ARMED,)}[state]
    bits = 0
    s = state
    for nxt in path:
        for to, req, forbid in supervisor_states.TABLE[s]:
            if to == nxt:
                bits |= (req & ~conds) | (forbid & conds)
                break
        s = nxt
    return bits & ~supervisor_states.C_ARM_SWITCH


def refusal_text(state, conds):
    """Why the supervisor does not arm, in words (its condition bits), or None."""
    return blocker_text(arm_blockers(state, conds))


def blocker_text(bits):
    """The condition bits of ``arm_blockers`` in words, or None."""
    words = [COND_REASON[b] for b in sorted(COND_REASON) if bits & b]
    if not words:
        return None
    return ", ".join(words)


def check_url(url):
    """A pymavlink connection string the bridge accepts; raises ToolError (usage)."""
    m = _URL.match(url or "")
    if not m or not 0 < int(m.group(3)) < 65536:
        raise pc_link.ToolError("invalid MAVLink endpoint %r (udpout:HOST:PORT, udpin:HOST:PORT, "
                          "tcpin:HOST:PORT or tcp:HOST:PORT; default %s)" % (url, DEFAULT_URL),
                          pc_link.EXIT_USAGE)
    return url


def open_mavlink(url, sysid=1, compid=MAV.MAV_COMP_ID_AUTOPILOT1):
    """pymavlink connection for the vehicle side (MAVLink 2); raises ToolError."""
    check_url(url)
    try:
        conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid,
                                          dialect="common", input=url.startswith(("udpin", "udp:", "tcpin")))
    except Exception as e:
        raise pc_link.ToolError("cannot open MAVLink endpoint %s: %s" % (url, pc_link._first_line(e)),
                          pc_link.EXIT_PORT)
    if MAV.WIRE_PROTOCOL_VERSION != "2.0":      # pragma: no cover (env set above)
        raise pc_link.ToolError("pymavlink did not select MAVLink 2", pc_link.EXIT_FAIL)
    return conn


class _Job(object):
    """A COMMAND_LONG being carried out (arm / disarm): stage, deadline, sender."""

    def __init__(self, msg, arm, force, now):
        self.command = msg.command
        self.src = (msg.get_srcSystem(), msg.get_srcComponent())
        self.arm = arm
        self.force = force
        self.stage = 0
        self.token = 0
        self.t0 = now
        self.deadline = now + ANSWER_TIMEOUT_S
        self.cmd_seq = None
        self.switch_on = None
        self.blockers = 0       # condition bits seen standing in the way during the attempt


class Bridge(object):
    """One remote link <-> one MAVLink endpoint.  ``step()`` does one poll of
    both sides; ``run()`` loops.  Counters: ``tlm_n``, ``tlm_gaps``, ``cmd_n``,
    ``mav_in`` (messages from ground stations), ``mav_out``, ``overrides_sent``,
    ``manual_ignored`` (MANUAL_CONTROL without a fresh HEARTBEAT), ``gcs_lost``;
    ``texts`` is every STATUSTEXT sent (severity, text)."""

    def __init__(self, link, mav, sysid=1, out=None, err=None, clock=time.monotonic,
                 z_mode="positive"):
        self.link = link
        self.mav = mav
        self.sysid = sysid
        self.out = out if out is not None else sys.stdout
        self.err = err if err is not None else sys.stderr
        self.clock = clock
        self.z_mode = z_mode
        self.t_start = clock()
        self.health = pc_health.LinkHealth(link.name)
        self.tlm = None                # last protocol.radio.Telemetry
        self.tlm_time = None
        self.tlm_n = 0
        self.tlm_gaps = 0
        self.cmd = None                # last echoed protocol.radio.Command
        self.cmd_n = 0
        self.arm_status = {}           # token -> ArmStatus
        self.gcs = {}                  # (sysid, compid) -> time of its last HEARTBEAT
        self.gcs_alive = False
        self.gcs_lost = 0
        self.override_active = False
        self.override_sent_at = None
        self._override_pending = None
        self.overrides_sent = 0
        self.manual_ignored = 0
        self.mav_in = 0
        self.mav_out = 0
        self.texts = []
        self.job = None
        self._param_wait = {}          # param id -> [deadline, request kind]
        self._next_hb = self.t_start
        self._next_rc = self.t_start
        self._last_seq = None
        self._ev = None
        self._state = None
        self._refused_shown = False
        self._stale_shown = False
        self._text_id = 0

    # ---- output helpers ---------------------------------------------------------------
    def ms(self):
        return int((self.clock() - self.t_start) * 1000.0) & 0xFFFFFFFF

    def _send(self, name, *args):
        getattr(self.mav.mav, name + "_send")(*args)
        self.mav_out += 1

    def say(self, severity, text):
        """STATUSTEXT (split into MAVLink 2 chunks of 50 characters) + a log line."""
        self.texts.append((severity, text))
        self._log(text)
        data = text.encode("ascii", "replace")
        if len(data) <= 50:
            self._send("statustext", severity, data, 0, 0)
            return
        self._text_id = self._text_id % 65535 + 1
        for k in range(0, len(data), 50):
            self._send("statustext", severity, data[k:k + 50], self._text_id, k // 50)

    def _log(self, text):
        try:
            self.out.write("%7.1f s  %s\n" % (self.clock() - self.t_start, text))
            self.out.flush()
        except (OSError, ValueError):
            pass

    def _ack(self, command, result, src, text=None):
        self._send("command_ack", command, result, 0, 0, src[0], src[1])

    # ---- the remote side ----------------------------------------------------------------
    def _on_serial(self, now, m):
        if isinstance(m, radio.Telemetry):
            self._on_telemetry(now, m)
        elif isinstance(m, radio.Command):
            self.cmd = m
            self.cmd_n += 1
        elif isinstance(m, serial_link.ArmStatus):
            self.arm_status[m.token] = m
        elif isinstance(m, serial_link.ParamValue):
            self._on_param_value(m)

    def _on_telemetry(self, now, t):
        if self._last_seq is not None:
            d = (t.seq - self._last_seq) & 0xFF
            if 1 < d < 128:
                self.tlm_gaps += d - 1
        self._last_seq = t.seq
        self.tlm = t
        self.tlm_time = now
        self.tlm_n += 1
        if self._stale_shown:
            self._stale_shown = False
            self.say(MAV.MAV_SEVERITY_INFO, "Telemetry from the drone is back")
        ms = self.ms()
        if t.qw == t.qw and t.qx == t.qx and t.qy == t.qy and t.qz == t.qz:
            roll, pitch, yaw = ned_euler(t.qw, t.qx, t.qy, t.qz)
            p, q, r = frd_rates(t.gx, t.gy, t.gz)
            self._send("attitude", ms, roll, pitch, yaw, _f(p), _f(q), _f(r))
        else:
            yaw = None
        rng = t.range_m
        cm = RANGE_MAX_CM + 1 if rng != rng else int(round(rng * 100.0))
        cm = min(cm, RANGE_MAX_CM + 1)
        self._send("distance_sensor", ms, RANGE_MIN_CM, RANGE_MAX_CM, cm,
                   MAV.MAV_DISTANCE_SENSOR_ULTRASOUND, 0, MAV.MAV_SENSOR_ROTATION_PITCH_270, 255)
        if t.z == t.z:
            self._send("altitude", int((self.clock() - self.t_start) * 1e6), t.z, math.nan, t.z,
                       t.z, math.nan, rng if rng == rng else math.nan)
            self._send("vfr_hud", 0.0, 0.0, heading_deg(yaw) if yaw is not None else 0, 0,
                       t.z, _f(t.vz))
        self._events(t)

    def _events(self, t):
        ev = tuple(getattr(t, a) for a, _s, _x in EVENTS)
        if self._ev is not None:
            for k in range(len(EVENTS)):
                n = (ev[k] - self._ev[k]) & 0xFF
                if 0 < n < 128:
                    self.say(EVENTS[k][1], EVENTS[k][2] + ("" if n == 1 else " (x%d)" % n))
        self._ev = ev
        st = t.sup_state
        if self._state is not None and st != self._state:
            self.say(MAV.MAV_SEVERITY_INFO, "State: %s" % STATE_TEXT.get(st, st))
        self._state = st
        # the pilot's (or an override's) arm switch is on, the FC does not arm: say why once
        refused = st in (supervisor_states.S_DISARMED, supervisor_states.S_READY) and bool(t.conds & supervisor_states.C_ARM_SWITCH)
        if refused and not self._refused_shown and self.job is None:
            why = refusal_text(st, t.conds) or "the arm switch must go off, then on"
            self.say(MAV.MAV_SEVERITY_WARNING, "Arming refused: " + why)
        self._refused_shown = refused

    def tlm_fresh(self, now=None):
        now = self.clock() if now is None else now
        return self.tlm is not None and now - self.tlm_time <= TELEMETRY_STALE_S

    # ---- periodic output --------------------------------------------------------------------
    def _periodic(self, now):
        if now >= self._next_hb:
            self._next_hb = max(self._next_hb + HEARTBEAT_PERIOD_S, now - HEARTBEAT_PERIOD_S)
            self._heartbeat(now)
        if now >= self._next_rc and self.cmd is not None:
            self._next_rc = max(self._next_rc + RC_PERIOD_S, now - RC_PERIOD_S)
            c = self.cmd

            def pwm(u):
                return int(round(1500 + 500 * u))
            self._send("rc_channels", self.ms(), 7, pwm(c.roll), pwm(c.pitch), pwm(c.alt_rate),
                       pwm(c.yaw_rate), 2000 if c.arm else 1000,
                       2000 if c.input_source == radio.INPUT_COMPANION else 1000,
                       2000 if c.kill else 1000, *([65535] * 11), 255)

    def _heartbeat(self, now):
        t = self.tlm if self.tlm_fresh(now) else None
        if self.tlm is not None and t is None and not self._stale_shown:
            self._stale_shown = True
            self.say(MAV.MAV_SEVERITY_CRITICAL, "No telemetry from the drone for %.1f s"
                     % TELEMETRY_STALE_S)
        last = self.tlm
        base = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | \
            MAV.MAV_MODE_FLAG_STABILIZE_ENABLED
        custom = 0
        if last is not None:
            if last.armed:
                base |= MAV.MAV_MODE_FLAG_SAFETY_ARMED
            custom = last.sup_state | (0x100 if last.companion_active else 0)
        if last is None:
            status = MAV.MAV_STATE_UNINIT
        elif t is None:
            status = MAV.MAV_STATE_CRITICAL
        else:
            status = _system_status(t)
        self._send("heartbeat", MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_GENERIC, base, custom,
                   status)
        present = 0
        for k in SENSORS:
            present |= SENSORS[k]
        enabled = present
        health = 0
        mv, ca = 65535, -1
        drop = 0
        if t is not None:
            c = t.conds
            imu_ok = not (c & (supervisor_states.C_SENSOR_FAULT | supervisor_states.C_BAD_SAMPLE))
            if imu_ok:
                health |= SENSORS["gyro"] | SENSORS["accel"]
            if imu_ok and c & supervisor_states.C_BIAS_SETTLED:
                health |= SENSORS["ahrs"]
            if t.range_m == t.range_m:
                health |= SENSORS["range"]
            if not t.companion_active:
                enabled &= ~SENSORS["vision"]
            health |= SENSORS["vision"] if t.companion_active else 0
            if not t.armed:
                enabled &= ~SENSORS["motors"]
            health |= SENSORS["motors"] if not t.failsafe and not t.kill else 0
            if not c & supervisor_states.C_LINK_LOST:
                health |= SENSORS["rc"]
            if t.battery_v == t.battery_v:
                health |= SENSORS["battery"]
                mv = min(65534, int(round(t.battery_v * 1000.0)))
            if t.battery_a == t.battery_a:
                ca = max(-1, min(32767, int(round(t.battery_a * 100.0))))
            n = self.tlm_n + self.tlm_gaps
            drop = int(round(10000.0 * self.tlm_gaps / n)) if n else 0
        self._send("sys_status", present, enabled, health, 0, mv, ca, -1, min(drop, 10000),
                   min(self.tlm_gaps, 65535), 0, 0, 0, 0)
        self._send("battery_status", 0, MAV.MAV_BATTERY_FUNCTION_ALL, MAV.MAV_BATTERY_TYPE_LIPO,
                   32767, [mv] + [65535] * 9, ca, -1, -1, -1)
        if last is not None:
            self._send("radio_status", rssi_byte(last.rssi_dbm),
                       rssi_byte(last.fc_rssi_dbm if last.fc_heard else math.nan), 100,
                       last.lqi & 0x7F, last.fc_lqi & 0x7F if last.fc_heard else 255,
                       self.tlm_gaps & 0xFFFF, 0)

    # ---- the ground-station side ---------------------------------------------------------
    def _on_mavlink(self, now, m):
        t = m.get_type()
        if t == "BAD_DATA" or m.get_srcSystem() == self.sysid:
            return
        self.mav_in += 1
        if t == "HEARTBEAT":
            self.gcs[(m.get_srcSystem(), m.get_srcComponent())] = now
            if not self.gcs_alive:
                self.gcs_alive = True
                self._log("ground station %d/%d connected" % (m.get_srcSystem(),
                                                             m.get_srcComponent()))
        elif t == "MANUAL_CONTROL":
            self._on_manual(now, m)
        elif t == "COMMAND_LONG":
            self._on_command(now, m)
        elif t == "PARAM_REQUEST_LIST":
            if self._for_me(m.target_system):
                for row in param_table.PARAMS:
                    self._param_request(row[0], None, now)
        elif t == "PARAM_REQUEST_READ":
            if self._for_me(m.target_system):
                row = self._param_row(m.param_id, m.param_index)
                if row is not None:
                    self._param_request(row[0], None, now)
        elif t == "PARAM_SET":
            if self._for_me(m.target_system):
                self._on_param_set(now, m)
        elif t == "MISSION_REQUEST_LIST":
            if self._for_me(m.target_system):          # no missions: say so at once
                self._send("mission_count", m.get_srcSystem(), m.get_srcComponent(), 0,
                           getattr(m, "mission_type", 0))

    def _for_me(self, target):
        return target in (0, self.sysid)

    def _gcs_fresh(self, now, src=None):
        if src is not None:
            t = self.gcs.get(src)
            return t is not None and now - t <= GCS_TIMEOUT_S
        return any(now - t <= GCS_TIMEOUT_S for t in self.gcs.values())

    def _on_manual(self, now, m):
        if m.target != self.sysid:
            return
        if not self._gcs_fresh(now, (m.get_srcSystem(), m.get_srcComponent())):
            self.manual_ignored += 1        # no HEARTBEAT from it: not a live ground station
            return
        alt, yaw, pitch, roll = manual_to_sticks(m.x, m.y, m.z, m.r, self.z_mode)
        self._override_pending = commands.make_override(alt, yaw, pitch, roll, timeout_s=OVERRIDE_TIMEOUT_S)
        self._flush_override(now)

    def _flush_override(self, now):
        o = self._override_pending
        if o is None:
            return
        if self.override_sent_at is not None and now - self.override_sent_at < OVERRIDE_MIN_PERIOD_S:
            return
        self.link.send(o)
        self._override_pending = None
        self.override_sent_at = now
        self.overrides_sent += 1
        if not self.override_active:
            self.override_active = True
            self._log("stick override from the ground station")

    def release_override(self):
        """StickOverride with timeout 0: the hand-held sticks fly again."""
        o = serial_link.StickOverride()
        o.timeout_s = 0.0
        self.link.send(o)
        self._override_pending = None
        self.override_active = False

    def _watchdog(self, now):
        if self.gcs_alive and not self._gcs_fresh(now):
            self.gcs_alive = False
            self.gcs_lost += 1
            had = self.override_active
            if had:
                self.release_override()
            self.say(MAV.MAV_SEVERITY_WARNING, "Ground station lost (no HEARTBEAT for %.0f s)%s"
                     % (GCS_TIMEOUT_S, ": sticks back to the remote" if had else ""))
        if self.override_active and self.override_sent_at is not None and \
                now - self.override_sent_at > OVERRIDE_TIMEOUT_S:
            self.override_active = False     # the remote has dropped it by itself
            self._log("stick override expired (no MANUAL_CONTROL for %.1f s)" % OVERRIDE_TIMEOUT_S)

    # ---- commands ----------------------------------------------------------------------------
    def _on_command(self, now, m):
        if not self._for_me(m.target_system) or m.target_component not in (0, 1):
            return
        src = (m.get_srcSystem(), m.get_srcComponent())
        cmd = m.command
        if cmd == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
            if self.job is not None:
                self._ack(cmd, MAV.MAV_RESULT_IN_PROGRESS, src)       # a retry while busy
                return
            if m.param1 not in (0.0, 1.0):
                self._ack(cmd, MAV.MAV_RESULT_DENIED, src)
                self.say(MAV.MAV_SEVERITY_WARNING, "Arm/disarm: param1 must be 1 or 0")
                return
            self._start_job(now, m, m.param1 == 1.0, m.param2 == float(FORCE_MAGIC))
        elif cmd in (MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            if cmd == MAV.MAV_CMD_REQUEST_MESSAGE and m.param1 != MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
                self._ack(cmd, MAV.MAV_RESULT_UNSUPPORTED, src)
                return
            self._ack(cmd, MAV.MAV_RESULT_ACCEPTED, src)
            self._send("autopilot_version", MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2 |
                       MAV.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT, 0, 0, 0, 0,
                       [0] * 8, [0] * 8, [0] * 8, 0, 0, 0)
        else:
            self._ack(cmd, MAV.MAV_RESULT_UNSUPPORTED, src)

    def _start_job(self, now, m, arm, force):
        src = (m.get_srcSystem(), m.get_srcComponent())
        cmd = m.command
        t = self.tlm if self.tlm_fresh(now) else None
        if arm:
            if t is None:
                self._ack(cmd, MAV.MAV_RESULT_TEMPORARILY_REJECTED, src)
                self.say(MAV.MAV_SEVERITY_WARNING, "Arming refused: no telemetry from the drone")
                return
            if t.armed:
                self._ack(cmd, MAV.MAV_RESULT_ACCEPTED, src)
                return
        elif t is not None and t.sup_state in _IN_AIR and not force:
            self._ack(cmd, MAV.MAV_RESULT_DENIED, src)
            self.say(MAV.MAV_SEVERITY_WARNING, "Disarm refused: flying (param2=21196 forces it)")
            return
        j = _Job(m, arm, force, now)
        self.job = j
        self._ack(cmd, MAV.MAV_RESULT_IN_PROGRESS, src)
        self._set_arm(j, 0)                  # both ways start by taking the arm bit away

    def _set_arm(self, j, arm):
        j.token = commands.new_token()
        self.link.send(serial_link.SetArm(arm, j.token))
        j.deadline = self.clock() + ANSWER_TIMEOUT_S

    def _finish(self, result, text=None, severity=MAV.MAV_SEVERITY_WARNING):
        j = self.job
        self.job = None
        self._ack(j.command, result, j.src)
        if text:
            self.say(severity, text)

    def _job_step(self, now):
        """Arm: SetArm(0) -> the FC sees arm = 0 (disarmed -> ready) -> SetArm(1) -> armed.
        Disarm: SetArm(0) -> the FC reports motors off.  Each wait has a deadline."""
        j = self.job
        if j is None:
            return
        st = self.arm_status.pop(j.token, None) if j.token else None
        t = self.tlm
        if j.stage == 2 and t is not None and self.tlm_time >= j.t_lift:
            j.blockers |= arm_blockers(t.sup_state, t.conds)
        if j.stage == 0:                     # waiting for ArmStatus of SetArm(0)
            if st is None:
                if now > j.deadline:
                    self._finish(MAV.MAV_RESULT_FAILED, "%s failed: no answer from the remote"
                                 % ("Arming" if j.arm else "Disarm"))
                return
            j.switch_on = bool(st.flags & serial_link.AS_SWITCH)
            if j.arm and not j.switch_on:
                self.link.send(serial_link.SetArm(1, commands.new_token()))      # leave the latch as it was
                self._finish(MAV.MAV_RESULT_DENIED,
                             "Arming refused: arm switch on the remote is off")
                return
            j.stage = 1
            j.cmd_seq = self.cmd.seq if self.cmd is not None else None
            j.token = 0
            j.deadline = now + ARM_TIMEOUT_S
            return
        if j.stage == 1:                     # the FC must show that it got arm = 0
            if j.arm:
                ok = (t is not None and now - self.tlm_time < 0.5 and not t.conds & supervisor_states.C_ARM_SWITCH
                      and not t.armed and self._fc_has_seen(j))
            else:
                ok = t is not None and not t.armed and self._fc_has_seen(j)
            if ok:
                if not j.arm:
                    self._finish(MAV.MAV_RESULT_ACCEPTED, "Disarmed by the ground station",
                                 MAV.MAV_SEVERITY_INFO)
                    return
                j.stage = 2
                j.t_lift = now
                self._set_arm(j, 1)
                return
            if now > j.deadline:
                if j.arm:
                    self._finish(MAV.MAV_RESULT_FAILED, "Arming failed: the FC does not "
                                 "hear the remote (%s)" % self._why())
                elif not self.tlm_fresh(now):
                    self._finish(MAV.MAV_RESULT_ACCEPTED, "Disarm latched on the remote (no "
                                 "telemetry to confirm it)")
                else:
                    self._finish(MAV.MAV_RESULT_FAILED, "Disarm failed: the FC still reports "
                                 "armed")
            return
        if j.stage == 2:                     # ArmStatus of SetArm(1), then armed
            if st is not None:
                j.token = 0
                j.deadline = now + ARM_TIMEOUT_S
            if j.token:
                if now > j.deadline:
                    self._finish(MAV.MAV_RESULT_FAILED, "Arming failed: no answer from the remote")
                return
            if t is not None and t.armed:
                self._finish(MAV.MAV_RESULT_ACCEPTED, "Armed by the ground station",
                             MAV.MAV_SEVERITY_INFO)
            elif now > j.deadline:
                why = blocker_text(j.blockers)
                self._finish(MAV.MAV_RESULT_DENIED, "Arming refused: " + (why or self._why()))

    def _fc_has_seen(self, j):
        """The FC has accepted a Command sent after our SetArm (its cmd_seq moved past
        the last echo we had seen when the remote confirmed)."""
        if j.cmd_seq is None:
            return True
        d = (self.tlm.cmd_seq - j.cmd_seq) & 0xFF
        return 0 < d < 128

    def _why(self):
        t = self.tlm
        if t is None or not self.tlm_fresh():
            return "no telemetry from the drone"
        return (refusal_text(t.sup_state, t.conds) or
                "supervisor state %s" % STATE_TEXT.get(t.sup_state, t.sup_state))

    # ---- parameters -----------------------------------------------------------------------
    def _param_row(self, name, index):
        if index is not None and index >= 0:
            return param_table.PARAMS[index] if index < len(param_table.PARAMS) else None
        try:
            name = name.decode("ascii", "replace") if isinstance(name, bytes) else str(name)
        except Exception:
            return None
        return param_table.by_name(name.split("\x00")[0])

    def _param_request(self, pid, value, now):
        self.link.send(serial_link.ParamRead(pid) if value is None else serial_link.ParamWrite(pid, value))
        self._param_wait[pid] = now + ANSWER_TIMEOUT_S

    def _on_param_set(self, now, m):
        row = self._param_row(m.param_id, -1)
        if row is None:
            return                            # unknown name: MAVLink says ignore
        v = m.param_value
        if row[3] is None:
            self.say(MAV.MAV_SEVERITY_WARNING, "%s is read only" % row[1])
            self._param_request(row[0], None, now)
        elif not (isinstance(v, float) and math.isfinite(v) and row[3] <= v <= row[4]):
            self.say(MAV.MAV_SEVERITY_WARNING, "%s: %r is out of range [%g, %g], not set"
                     % (row[1], v, row[3], row[4]))
            self._param_request(row[0], None, now)
        else:
            self._param_request(row[0], float(v), now)

    def _on_param_value(self, m):
        self._param_wait.pop(m.param_id, None)
        row = param_table.row(m.param_id)
        if row is None:
            return
        if m.status == serial_link.PARAM_REJECTED:
            self.say(MAV.MAV_SEVERITY_WARNING, "%s: the remote rejected the value" % row[1])
        idx = param_table.PARAMS.index(row)
        self._send("param_value", row[1].encode(), m.value, MAV.MAV_PARAM_TYPE_REAL32,
                   len(param_table.PARAMS), idx)

    # ---- the loop ------------------------------------------------------------------------------
    def start(self):
        """The one frame the bridge sends by itself: SetMode(binary), so that a
        remote left in terminal or quiet mode talks binary (it moves nothing)."""
        self.health.start(self.clock())
        self.link.send(serial_link.SetMode(serial_link.MODE_BINARY, commands.new_token()))

    def step(self):
        now = self.clock()
        n0 = self.link.rx_bytes
        msgs = self.link.poll()
        if self.link.rx_bytes != n0:
            self.health.data(now)
        for m in msgs:
            self._on_serial(now, m)
        st = self.link.decoder.stats
        for w in self.health.check(now, st.ok, self.link.rx_bytes, st.rejected,
                                   st.get("bad_version"), self.link.echoes()):
            self._log("warning: " + w)
        for _ in range(200):
            m = self.mav.recv_match(blocking=False)
            if m is None:
                break
            self._on_mavlink(now, m)
        now = self.clock()
        self._flush_override(now)
        self._watchdog(now)
        self._job_step(now)
        for pid in [p for p, d in self._param_wait.items() if now > d]:
            del self._param_wait[pid]         # unanswered: the ground station asks again
        self._periodic(now)

    def run(self, duration=None, stop=None):
        """Loop until ``duration`` [s] or ``stop`` (threading.Event); returns the exit status."""
        self.start()
        end = None if duration is None else self.t_start + duration
        try:
            while not (stop is not None and stop.is_set()):
                if end is not None and self.clock() >= end:
                    break
                self.step()
        finally:
            self.close()
        return pc_link.EXIT_OK

    def close(self):
        """Give the sticks back if a ground station was flying (best effort)."""
        if self.override_active or self._override_pending is not None:
            try:
                self.release_override()
            except pc_link.ToolError:
                pass

    def summary(self):
        return ("bridged %.1f s: telemetry %d (gaps %d), command echoes %d, MAVLink %d out / %d in, "
                "stick overrides %d, ground station lost %d time(s)"
                % (self.clock() - self.t_start, self.tlm_n, self.tlm_gaps, self.cmd_n,
                   self.mav_out, self.mav_in, self.overrides_sent, self.gcs_lost))


def _f(x):
    return x if x == x else 0.0


def _system_status(t):
    s = t.sup_state
    if s in (supervisor_states.S_FAILSAFE_CUT, supervisor_states.S_KILLED):
        return MAV.MAV_STATE_EMERGENCY
    if s == supervisor_states.S_FAILSAFE_LAND:
        return MAV.MAV_STATE_CRITICAL
    if s in _MOTORS_ON:
        return MAV.MAV_STATE_ACTIVE
    if not t.conds & supervisor_states.C_BIAS_SETTLED:
        return MAV.MAV_STATE_CALIBRATING
    return MAV.MAV_STATE_STANDBY


def main_mavlink(port, baud=pc_link.BAUD, url=DEFAULT_URL, sysid=1, duration=None, z_mode="positive",
                 out=None, err=None, stop=None, on_bridge=None):
    """The CLI body: open both ends, bridge, print a summary; returns the exit status."""
    out = out if out is not None else sys.stdout
    err = err if err is not None else sys.stderr
    check_url(url)
    ser = pc_link.open_port(port, baud, timeout=0.01)
    link = pc_link.RemoteLink(ser, port)
    try:
        mav = open_mavlink(url, sysid)
        try:
            b = Bridge(link, mav, sysid, out, err, z_mode=z_mode)
            if on_bridge is not None:
                on_bridge(b)
            err.write("fc-remote mavlink: %s <-> %s (MAVLink 2, system %d; Ctrl-C stops)\n"
                      % (port, url, sysid))
            err.flush()
            try:
                code = b.run(duration, stop)
            except KeyboardInterrupt:
                b.close()
                code = pc_link.EXIT_OK
            err.write("fc-remote mavlink: %s\n" % b.summary())
            return code
        finally:
            try:
                mav.close()
            except Exception:
                pass
    finally:
        link.close()
