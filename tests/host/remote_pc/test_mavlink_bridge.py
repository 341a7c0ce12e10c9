"""``fc-remote mavlink``: the bridge against a ground station we did not write.

The ground station is pymavlink's ``mavutil`` (a UDP endpoint, MAVLink 2, its
own parser and CRCs); the vehicle is the emulator (the real remote firmware,
the 433 MHz channel model, the real FC firmware and the plant).  References:
the plant's true state and the firmware objects inside the emulator (not the
bridge's own output), scipy's rotations for the frame conversion, the
supervisor's own ``transition`` for the arming reasons, the parameter table
for the PARAM protocol.
"""
import contextlib
import io
import math
import os
import queue
import random
import socket
import subprocess
import sys
import threading
import time

import numpy as np
from scipy.spatial.transform import Rotation

from fc_firmware import supervisor_states
from host_sim import scenario as sim_scenario
from protocol import radio
from radio_remote import param_table
from remote_pc import mavlink_bridge
from remote_pc.emulator import Emulator
from pymavlink import mavutil

MAV = mavutil.mavlink
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

SWITCH_ON_TOML = """
name = "switch-on"
description = "arm switch on from power-up: the FC refuses until the switch goes off and on"
duration_s = 86400.0
seed = 3
[world]
remote_position_m = [-2.0, 0.0, 1.0]
[[sticks]]
t = 0.0
arm = true
hold = true
"""
SWITCH_OFF_TOML = SWITCH_ON_TOML.replace("arm = true", "arm = false").replace(
    "switch-on", "switch-off")


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


# ---- pure mappings against independent references -----------------------------------
def _scipy_ned(qw, qx, qy, qz):
    # R_ned_frd = T * R_enu_flu * F, Euler Z-Y-X (yaw, pitch, roll)
    r = Rotation.from_quat([qx, qy, qz, qw]).as_matrix()
    t = np.array([[0.0, 1, 0], [1, 0, 0], [0, 0, -1]])
    f = np.diag([1.0, -1, -1])
    m = t @ r @ f
    yaw, pitch, roll = Rotation.from_matrix(m).as_euler("ZYX")
    return roll, pitch, yaw


def _ang(a, b):
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def test_attitude_frames_against_scipy_and_physical_cases():
    rng = random.Random(5)
    for _ in range(300):
        q = [rng.gauss(0, 1) for _ in range(4)]
        n = math.sqrt(sum(x * x for x in q))
        q = [x / n for x in q]
        r0, p0, y0 = _scipy_ned(*q)
        r1, p1, y1 = mavlink_bridge.ned_euler(*q)
        if abs(abs(p0) - math.pi / 2) < 1e-3:
            continue                                  # gimbal lock: roll/yaw not unique
        assert _ang(r0, r1) < 1e-9 and abs(p0 - p1) < 1e-9 and _ang(y0, y1) < 1e-9
    # physical: body x (nose) east, level -> heading 90 deg
    r, p, y = mavlink_bridge.ned_euler(1.0, 0.0, 0.0, 0.0)
    assert abs(r) < 1e-12 and abs(p) < 1e-12 and abs(y - math.pi / 2) < 1e-12
    assert mavlink_bridge.heading_deg(y) == 90
    # nose north: rotate +90 deg about world up (counter-clockwise seen from above)
    c = math.cos(math.pi / 4)
    assert abs(mavlink_bridge.ned_euler(c, 0.0, 0.0, c)[2]) < 1e-12
    # nose up 10 deg: rotation about body y (left) by -10 deg -> MAVLink pitch +10 deg
    a = math.radians(-10) / 2
    assert abs(mavlink_bridge.ned_euler(math.cos(a), 0.0, math.sin(a), 0.0)[1] - math.radians(10)) < 1e-12
    # right wing down: rotation about body x (forward) by +20 deg -> MAVLink roll +20 deg
    a = math.radians(20) / 2
    assert abs(mavlink_bridge.ned_euler(math.cos(a), math.sin(a), 0.0, 0.0)[0] - math.radians(20)) < 1e-12
    # a yaw to the left (counter-clockwise, gz > 0 about z up) is a negative NED yaw rate
    assert mavlink_bridge.frd_rates(0.1, 0.2, 0.3) == (0.1, -0.2, -0.3)


def test_manual_control_mapping_and_rssi_byte():
    assert mavlink_bridge.manual_to_sticks(0, 0, 500, 0) == (0.0, 0.0, 0.0, 0.0)
    assert mavlink_bridge.manual_to_sticks(1000, -1000, 1000, 500) == (1.0, 0.5, 1.0, -1.0)
    assert mavlink_bridge.manual_to_sticks(0, 0, 0, 0)[0] == -1.0            # throttle down: descend
    assert mavlink_bridge.manual_to_sticks(32767, 32767, 32767, 32767) == (0.0, 0.0, 0.0, 0.0)  # invalid
    assert mavlink_bridge.manual_to_sticks(2000, 0, -3000, 0) == (-1.0, 0.0, 1.0, 0.0)          # clamped
    assert mavlink_bridge.manual_to_sticks(0, 0, 0, 0, "signed") == (0.0, 0.0, 0.0, 0.0)
    assert mavlink_bridge.manual_to_sticks(0, 0, -500, 0, "signed")[0] == -0.5
    for dbm in (-10.5, -60.0, -74.5, -127.0):
        b = mavlink_bridge.rssi_byte(dbm)
        assert 0 <= b < 255 and (b - 256 if b > 127 else b) == round(dbm)
    assert mavlink_bridge.rssi_byte(-138.0) == (-127) & 0xFF and mavlink_bridge.rssi_byte(float("nan")) == 255


def _arms_eventually(state, conds):
    """The real supervisor table: switch the arm bit off, then on, holding the
    other conditions; does it reach ``armed``?"""
    s = state
    for arm in (0, 0, 0, supervisor_states.C_ARM_SWITCH, supervisor_states.C_ARM_SWITCH, supervisor_states.C_ARM_SWITCH):
        s = supervisor_states.transition(supervisor_states.TABLE, s, (conds & ~supervisor_states.C_ARM_SWITCH) | arm)
        if s == supervisor_states.S_ARMED:
            return True
    return False


def test_arm_blockers_agree_with_the_supervisor_table():
    relevant = (supervisor_states.C_STICK_LOW | supervisor_states.C_KILL | supervisor_states.C_LINK_LOST | supervisor_states.C_BIAS_SETTLED |
                supervisor_states.C_SENSOR_FAULT | supervisor_states.C_BAD_SAMPLE)
    n = 0
    for state in (supervisor_states.S_DISARMED, supervisor_states.S_READY, supervisor_states.S_KILLED, supervisor_states.S_FAILSAFE_CUT):
        for conds in range(1 << supervisor_states.N_CONDS):
            if conds & ~(relevant | supervisor_states.C_ARM_SWITCH):
                continue
            b = mavlink_bridge.arm_blockers(state, conds)
            assert (b == 0) == _arms_eventually(state, conds), (state, hex(conds))
            if b:
                assert mavlink_bridge.refusal_text(state, conds)
            n += 1
    assert n == 4 * 128
    assert "gyro bias" in mavlink_bridge.refusal_text(supervisor_states.S_DISARMED, supervisor_states.C_STICK_LOW)
    assert "stick" in mavlink_bridge.refusal_text(supervisor_states.S_READY, supervisor_states.C_BIAS_SETTLED)
    assert "kill" in mavlink_bridge.refusal_text(supervisor_states.S_KILLED, supervisor_states.C_KILL | supervisor_states.C_BIAS_SETTLED | supervisor_states.C_STICK_LOW)


def test_missed_loop_periods_become_a_warning():
    # telemetry version 3 carries the FC board's overrun count modulo 256: every
    # increase (across the wrap) is one STATUSTEXT warning with the count
    class _Sink(object):
        def __getattr__(self, name):
            return lambda *a: None

    class _Mav(object):
        mav = _Sink()

    class _Link(object):
        name = "test"

    b = mavlink_bridge.Bridge(_Link(), _Mav(), out=io.StringIO(), err=io.StringIO())
    t = radio.Telemetry()
    for n in (0, 0, 1, 4, 4, 250, 4):
        t.overruns = n
        b._events(t)
    late = [(sev, x) for sev, x in b.texts if "FC loop late" in x]
    msg = "FC loop late: a 2.5 ms period was missed"
    # 0->1: one; 1->4: three; 4->250 reads as a step back (>= 128), not reported; 250->4
    # across the wrap: ten
    assert [x for _s, x in late] == [msg, msg + " (x3)", msg + " (x10)"]
    assert all(sev == MAV.MAV_SEVERITY_WARNING for sev, _x in late)


# ---- the chain: mavutil <-UDP-> bridge <-pty-> emulated remote + drone ---------------------
class Gcs(object):
    """pymavlink ground station in a thread: collects every message, sends its
    HEARTBEAT at 1 Hz and a MANUAL_CONTROL at 20 Hz while enabled."""

    def __init__(self, port):
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % port, source_system=255,
                                               source_component=190)
        self.msgs = []
        self.lock = threading.Lock()
        self.heartbeat = True
        self.manual = None            # (x, y, z, r) or None
        self.last_hb_sent = None
        self.out = queue.Queue()
        self.stop = threading.Event()
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _run(self):
        nhb = nman = 0.0
        while not self.stop.is_set():
            now = time.monotonic()
            if self.heartbeat and now >= nhb:
                nhb = now + 1.0
                self.last_hb_sent = now
                self.conn.mav.heartbeat_send(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if self.manual is not None and now >= nman:
                nman = now + 0.05
                x, y, z, r = self.manual
                self.conn.mav.manual_control_send(1, x, y, z, r, 0)
            try:
                while True:
                    fn = self.out.get_nowait()
                    fn(self.conn.mav)
            except queue.Empty:
                pass
            m = self.conn.recv_match(blocking=True, timeout=0.02)
            if m is not None and m.get_type() != "BAD_DATA":
                with self.lock:
                    self.msgs.append((time.monotonic(), m))

    def send(self, fn):
        self.out.put(fn)

    def since(self, t0, mtype):
        with self.lock:
            return [m for (t, m) in self.msgs if t >= t0 and m.get_type() == mtype]

    def last(self, mtype):
        with self.lock:
            for t, m in reversed(self.msgs):
                if m.get_type() == mtype:
                    return m
        return None

    def wait(self, pred, timeout, mtype, t0=None):
        t0 = time.monotonic() if t0 is None else t0
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for m in self.since(t0, mtype):
                if pred(m):
                    return m
            time.sleep(0.02)
        return None

    def command(self, cmd, p1=0.0, p2=0.0):
        t0 = time.monotonic()
        self.send(lambda mav: mav.command_long_send(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0))
        return t0

    def ack(self, t0, cmd, timeout=8.0):
        """The final COMMAND_ACK of ``cmd`` sent after t0 (IN_PROGRESS skipped)."""
        return self.wait(lambda m: m.command == cmd and m.result != MAV.MAV_RESULT_IN_PROGRESS,
                         timeout, "COMMAND_ACK", t0)

    def text_seen(self, t0, pred, timeout=5.0):
        """True once a STATUSTEXT since t0 satisfies pred (the bridge sends its
        STATUSTEXT after the COMMAND_ACK, so it may still be on its way)."""
        end = time.monotonic() + timeout
        while True:
            if any(pred(x) for x in self.texts(t0)):
                return True
            if time.monotonic() >= end:
                return False
            time.sleep(0.02)

    def texts(self, t0):
        """STATUSTEXT texts since t0, MAVLink 2 chunks (same id, chunk_seq 0, 1, ...) joined."""
        out = []
        last_id = 0
        for m in self.since(t0, "STATUSTEXT"):
            if m.id and m.id == last_id and m.chunk_seq > 0:
                out[-1] += m.text
            else:
                out.append(m.text)
            last_id = m.id
        return out

    def close(self):
        self.stop.set()
        self.th.join(5.0)
        self.conn.close()


@contextlib.contextmanager
def chain(scenario="bench", speed=2.0):
    sc = sim_scenario.loads(scenario, "test") if scenario.lstrip().startswith("name") else scenario
    emu = Emulator(sc, speed=speed)
    path = emu.open_pty()
    stop = threading.Event()
    te = threading.Thread(target=emu.serve, kwargs={"stop": stop}, daemon=True)
    te.start()
    port = free_udp_port()
    gcs = Gcs(port)
    box = {}
    import io
    out, err = io.StringIO(), io.StringIO()

    def run():
        box["code"] = mavlink_bridge.main_mavlink(path, url="udpout:127.0.0.1:%d" % port, out=out, err=err,
                                      stop=stop, on_bridge=lambda b: box.setdefault("b", b))
    tb = threading.Thread(target=run, daemon=True)
    tb.start()
    try:
        assert gcs.wait(lambda m: True, 20.0, "HEARTBEAT") is not None, err.getvalue()
        yield emu, gcs, box["b"]
    finally:
        stop.set()
        tb.join(10.0)
        te.join(10.0)
        gcs.close()
        emu.close()
    assert box.get("code") == 0, err.getvalue()
    assert "Traceback" not in err.getvalue() + out.getvalue()


def climb_ok(climbed, t):
    """The climb [m] if it does not exceed the commanded 0.5 m/s over t [s], else 0."""
    return climbed if climbed <= 0.5 * t + 0.1 else 0.0


def _true_alt(emu):
    p = emu.world.plant
    return p.pz + emu.world.veh.sensor_height - p.world.floor_at(p.px, p.py)


BENCH_KILL_TOML = """
name = "bench-kill"
description = "bench, then the pilot's kill gesture at 16 s"
duration_s = 86400.0
seed = 1
[world]
remote_position_m = [-2.0, 0.0, 1.0]
[[sticks]]
t = 0.0
arm = false
[[sticks]]
t = 5.0
arm = true
hold = true
[[sticks]]
t = 16.0
left_y = -1.0
hold = true
"""


def test_every_message_with_plausible_values():
    with chain(BENCH_KILL_TOML) as (emu, gcs, b):
        # the bench pilot switches the arm switch on at 5 s: wait until the FC is armed
        hb = gcs.wait(lambda m: m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, 25.0, "HEARTBEAT")
        assert hb is not None
        time.sleep(1.5)
        t0 = time.monotonic()
        time.sleep(2.2)
        hb = gcs.since(t0, "HEARTBEAT")
        assert 1 <= len(hb) <= 4                              # 1 Hz over 2.2 s of wall time
        h = hb[-1]
        assert h.type == MAV.MAV_TYPE_QUADROTOR and h.autopilot == MAV.MAV_AUTOPILOT_GENERIC
        tl = emu.world.remote.telemetry                       # what the remote received
        assert h.custom_mode & 0xFF == tl.sup_state == supervisor_states.S_ARMED
        assert h.system_status == MAV.MAV_STATE_ACTIVE and h.get_header().srcSystem == 1
        s = gcs.last("SYS_STATUS")
        assert abs(s.voltage_battery / 1000.0 - tl.battery_v) < 0.2 and 9.0 < tl.battery_v < 13.0
        for k in ("gyro", "accel", "ahrs", "rc", "battery", "range"):
            assert s.onboard_control_sensors_health & mavlink_bridge.SENSORS[k], k
        assert s.onboard_control_sensors_enabled & mavlink_bridge.SENSORS["motors"]       # armed
        a = gcs.last("ATTITUDE")
        assert abs(a.roll) < math.radians(3) and abs(a.pitch) < math.radians(3)
        # the plant's true attitude (ENU, body FLU) converted by scipy: yaw within 3 deg
        pl = emu.world.plant
        yaw_true = _scipy_ned(pl.qw, pl.qx, pl.qy, pl.qz)[2]
        assert _ang(a.yaw, yaw_true) < math.radians(3), (a.yaw, yaw_true)
        d = gcs.last("DISTANCE_SENSOR")
        assert d.type == MAV.MAV_DISTANCE_SENSOR_ULTRASOUND
        assert d.orientation == MAV.MAV_SENSOR_ROTATION_PITCH_270
        # the raw sonar readings (with the simulated prop-wash spikes the FC's filter
        # rejects): their median is the true height of the sensor above the floor
        ds = sorted(m.current_distance for m in gcs.since(t0, "DISTANCE_SENSOR"))
        assert len(ds) >= 10 and abs(ds[len(ds) // 2] / 100.0 - _true_alt(emu)) < 0.03
        al = gcs.last("ALTITUDE")
        assert abs(al.altitude_relative - _true_alt(emu)) < 0.1
        rs = gcs.last("RADIO_STATUS")
        as_dbm = lambda v: v - 256 if v > 127 else v
        assert -120 < as_dbm(rs.rssi) < -10 and -120 < as_dbm(rs.remrssi) < -10
        assert 0 <= rs.noise <= 127 and 0 <= rs.remnoise <= 127       # the two LQIs
        # remrssi: the RSSI at which the FC heard the remote, relayed by telemetry.  Each
        # packet draws its own shadowing (sigma 2 dB, host_sim/channels.LinkBudget) and the
        # RADIO_STATUS may relay an older packet than the remote's latest telemetry, so
        # compare with the remote->FC link's mean RSSI: within 4 sigma + the 0.5 dB code step
        up = emu.world.radio_up.budget
        assert abs(as_dbm(rs.remrssi) - up.mean_rssi_dbm()) <= 4 * up.shadow + 0.5, (
            rs.remrssi, up.mean_rssi_dbm(), tl.fc_rssi_dbm)
        rc = gcs.last("RC_CHANNELS")
        assert rc.chan5_raw == 2000 and abs(rc.chan3_raw - 1500) <= 1     # arm on, stick centred
        assert len(gcs.since(t0, "ATTITUDE")) >= 2 * 10 * 0.6          # ~10 Hz of simulated time
        texts = gcs.texts(0.0)
        assert "State: armed" in texts
        # a supervisor event: the pilot's kill gesture at 16 s (simulated) -> STATUSTEXT,
        # HEARTBEAT disarmed with the killed state in custom_mode and EMERGENCY status
        k = gcs.wait(lambda m: m.text.startswith("Kill"), 20.0, "STATUSTEXT")
        assert k is not None and k.severity == MAV.MAV_SEVERITY_ALERT
        assert emu.world.t >= 16.0
        h = gcs.wait(lambda m: m.custom_mode & 0xFF == supervisor_states.S_KILLED, 4.0, "HEARTBEAT")
        assert h is not None and not h.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
        assert h.system_status == MAV.MAV_STATE_EMERGENCY


def test_arm_refused_then_armed_climb_and_override_dropped():
    with chain(SWITCH_ON_TOML, speed=1.0) as (emu, gcs, b):
        # the switch was on at power-up: the FC refuses (it must see it off first), and
        # before the gyro bias has settled an arm is refused with that reason
        assert gcs.wait(lambda m: True, 5.0, "ATTITUDE") is not None
        assert emu.world.t < 3.0
        t0 = gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        ack = gcs.ack(t0, MAV.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack is not None and ack.result == MAV.MAV_RESULT_DENIED
        assert gcs.text_seen(t0, lambda x: "Arming refused" in x and "gyro bias" in x), gcs.texts(t0)
        assert not emu.world.remote.telemetry.armed
        # after the bias settled (4 s still): accepted, and the FC's own state says armed
        assert gcs.wait(lambda m: m.system_status == MAV.MAV_STATE_STANDBY, 15.0, "HEARTBEAT")
        t0 = gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        ack = gcs.ack(t0, MAV.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack is not None and ack.result == MAV.MAV_RESULT_ACCEPTED, gcs.texts(t0)
        assert emu.world.fw_out is not None and emu.world.remote.telemetry.armed
        assert gcs.wait(lambda m: m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED, 3.0, "HEARTBEAT")
        # climb with MANUAL_CONTROL (a gamepad's throttle up), read the altitude back
        z0 = gcs.last("ALTITUDE").altitude_relative
        gcs.manual = (0, 0, 1000, 0)          # full stick: 0.5 m/s (STICK_ALT_RATE_MAX)
        t_start = emu.world.t
        t_end = t_start + 4.0
        end = time.monotonic() + 20.0
        while emu.world.t < t_end and time.monotonic() < end:
            time.sleep(0.05)
        assert emu.world.remote._override is not None            # the override is in the path
        assert abs(emu.world.remote.cmd.alt_rate - 1.0) < 1e-3
        time.sleep(0.3)
        al = gcs.last("ALTITUDE")
        climbed = al.altitude_relative - z0
        assert 0.6 < climb_ok(climbed, emu.world.t - t_start), (z0, al.altitude_relative)
        assert abs(al.altitude_relative - _true_alt(emu)) < 0.15
        assert 0.2 < gcs.last("VFR_HUD").climb < 0.6
        # the ground station goes silent: the override drops, the hand-held sticks fly
        t0 = time.monotonic()
        gcs.manual = None
        gcs.heartbeat = False
        end = time.monotonic() + 5.0
        while emu.world.remote._override is not None and time.monotonic() < end:
            time.sleep(0.02)
        assert emu.world.remote._override is None
        assert abs(emu.world.remote.cmd.alt_rate) < 1e-9          # the pilot's centred stick
        lost = gcs.wait(lambda m: m.text.startswith("Ground station lost"), 6.0, "STATUSTEXT", t0)
        assert lost is not None
        t_lost = time.monotonic()
        assert 3.0 <= t_lost - gcs.last_hb_sent <= 4.5      # 3 s after the last HEARTBEAT
        assert b.gcs_lost == 1 and not b.override_active
        rc = gcs.wait(lambda m: abs(m.chan3_raw - 1500) <= 1, 3.0, "RC_CHANNELS", t0)
        assert rc is not None
        # it holds its altitude on the centred sticks (still armed, not climbing)
        za = gcs.last("ALTITUDE").altitude_relative
        time.sleep(1.0)
        zb = gcs.last("ALTITUDE").altitude_relative
        assert abs(zb - za) < 0.15 and gcs.last("HEARTBEAT").base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
        # MANUAL_CONTROL without a HEARTBEAT is not a live ground station: ignored
        n = b.overrides_sent
        gcs.manual = (0, 0, 1000, 0)
        time.sleep(0.6)
        gcs.manual = None
        assert b.overrides_sent == n and b.manual_ignored > 0
        assert emu.world.remote._override is None
        # back: a disarm in flight is refused (a forced one, param2 = 21196, would stop the
        # motors in the air); land with the throttle down, then disarm
        gcs.heartbeat = True
        time.sleep(1.2)
        assert emu.world.remote.telemetry.sup_state == supervisor_states.S_FLYING
        t0 = gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        assert gcs.ack(t0, MAV.MAV_CMD_COMPONENT_ARM_DISARM).result == MAV.MAV_RESULT_DENIED
        assert gcs.text_seen(t0, lambda x: "Disarm refused" in x), gcs.texts(t0)
        assert emu.world.remote.telemetry.armed
        gcs.manual = (0, 0, 0, 0)                 # throttle down: descend at 0.5 m/s
        end = time.monotonic() + 20.0
        while emu.world.remote.telemetry.sup_state != supervisor_states.S_LANDED and time.monotonic() < end:
            time.sleep(0.05)
        assert emu.world.remote.telemetry.sup_state == supervisor_states.S_LANDED
        # the bridge decides on the telemetry relayed to it (one serial hop later)
        while (b.tlm is None or b.tlm.sup_state != supervisor_states.S_LANDED) and time.monotonic() < end:
            time.sleep(0.02)
        gcs.manual = (0, 0, 500, 0)
        t0 = gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        assert gcs.ack(t0, MAV.MAV_CMD_COMPONENT_ARM_DISARM).result == MAV.MAV_RESULT_ACCEPTED
        assert not emu.world.remote.telemetry.armed and max(emu.world.fw_out.motors) == 0.0
        gcs.manual = None
        # the disarm is latched on the remote: it stays disarmed with the pilot's switch on
        time.sleep(2.0)
        assert not emu.world.remote.telemetry.armed and emu.world.remote.pc_disarm
        assert not gcs.last("HEARTBEAT").base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED


def test_arm_refused_when_the_remote_switch_is_off():
    with chain(SWITCH_OFF_TOML, speed=2.0) as (emu, gcs, b):
        assert gcs.wait(lambda m: m.system_status == MAV.MAV_STATE_STANDBY, 20.0, "HEARTBEAT")
        t0 = gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
        ack = gcs.ack(t0, MAV.MAV_CMD_COMPONENT_ARM_DISARM)
        assert ack.result == MAV.MAV_RESULT_DENIED
        assert gcs.text_seen(t0, lambda x: x == "Arming refused: arm switch on the remote is off"), gcs.texts(t0)
        time.sleep(1.0)
        assert not emu.world.remote.telemetry.armed and not emu.world.remote.pc_disarm
        t0 = gcs.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0.5)            # not 0 or 1
        assert gcs.ack(t0, MAV.MAV_CMD_COMPONENT_ARM_DISARM).result == MAV.MAV_RESULT_DENIED
        t0 = gcs.command(MAV.MAV_CMD_DO_SET_MODE, 1.0)
        assert gcs.ack(t0, MAV.MAV_CMD_DO_SET_MODE).result == MAV.MAV_RESULT_UNSUPPORTED


def test_parameters_list_set_and_read_back():
    with chain("bench") as (emu, gcs, b):
        t0 = time.monotonic()
        gcs.send(lambda mav: mav.param_request_list_send(1, 1))
        end = time.monotonic() + 10.0
        while len({m.param_id for m in gcs.since(t0, "PARAM_VALUE")}) < len(param_table.PARAMS) and \
                time.monotonic() < end:
            time.sleep(0.05)
        got = {m.param_id: m for m in gcs.since(t0, "PARAM_VALUE")}
        assert set(got) == {r[1] for r in param_table.PARAMS}
        for i, r in enumerate(param_table.PARAMS):
            m = got[r[1]]
            assert m.param_count == len(param_table.PARAMS) and m.param_index == i
            assert m.param_type == MAV.MAV_PARAM_TYPE_REAL32
        assert abs(got["deadband"].param_value - emu.world.remote.sticks.axes[0].deadband) < 1e-6
        assert got["version"].param_value == 2.0
        # set, and the value the remote read back comes back
        t0 = time.monotonic()
        gcs.send(lambda mav: mav.param_set_send(1, 1, b"deadband", 0.125, MAV.MAV_PARAM_TYPE_REAL32))
        m = gcs.wait(lambda m: m.param_id == "deadband", 5.0, "PARAM_VALUE", t0)
        assert m is not None and abs(m.param_value - 0.125) < 1e-7
        assert abs(emu.world.remote.sticks.axes[0].deadband - 0.125) < 1e-7
        t0 = time.monotonic()
        gcs.send(lambda mav: mav.param_request_read_send(1, 1, b"deadband", -1))
        m = gcs.wait(lambda m: m.param_id == "deadband", 5.0, "PARAM_VALUE", t0)
        assert abs(m.param_value - 0.125) < 1e-7
        # out of its range [0, 0.5]: not set; the current value and a STATUSTEXT come back
        t0 = time.monotonic()
        gcs.send(lambda mav: mav.param_set_send(1, 1, b"deadband", 0.9, MAV.MAV_PARAM_TYPE_REAL32))
        m = gcs.wait(lambda m: m.param_id == "deadband", 5.0, "PARAM_VALUE", t0)
        assert abs(m.param_value - 0.125) < 1e-7
        assert abs(emu.world.remote.sticks.axes[0].deadband - 0.125) < 1e-7
        assert gcs.text_seen(t0, lambda x: "out of range" in x), gcs.texts(t0)
        # read only; by index
        t0 = time.monotonic()
        gcs.send(lambda mav: mav.param_set_send(1, 1, b"version", 7.0, MAV.MAV_PARAM_TYPE_REAL32))
        m = gcs.wait(lambda m: m.param_id == "version", 5.0, "PARAM_VALUE", t0)
        assert m.param_value == 2.0 and gcs.text_seen(t0, lambda x: "read only" in x)
        t0 = time.monotonic()
        gcs.send(lambda mav: mav.param_request_read_send(1, 1, b"", 1))
        m = gcs.wait(lambda m: True, 5.0, "PARAM_VALUE", t0)
        assert m.param_id == param_table.PARAMS[1][1] and m.param_index == 1
        # the vehicle answers AUTOPILOT_VERSION (MAVLink 2 capability) and has no mission
        t0 = gcs.command(MAV.MAV_CMD_REQUEST_MESSAGE, float(MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
        av = gcs.wait(lambda m: True, 5.0, "AUTOPILOT_VERSION", t0)
        assert av.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_cli_bridge_process_and_bad_endpoint():
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    emu = subprocess.Popen([sys.executable, "-m", "remote_pc", "emulate", "--pty",
                            "--duration", "30", "--speed", "2"], cwd=REPO, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = emu.stdout.readline().strip()
        assert path.startswith("/dev/"), emu.stderr.read()
        port = free_udp_port()
        gcs = mavutil.mavlink_connection("udpin:127.0.0.1:%d" % port, source_system=255)
        br = subprocess.Popen([sys.executable, "-m", "remote_pc", "mavlink", path, "--to",
                               "udpout:127.0.0.1:%d" % port, "--duration", "6"], cwd=REPO,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=15)
        assert hb is not None and hb.type == MAV.MAV_TYPE_QUADROTOR
        assert gcs.recv_match(type="ATTITUDE", blocking=True, timeout=10) is not None
        out, err = br.communicate(timeout=30)
        assert br.returncode == 0, err
        assert "bridged" in err and "Traceback" not in err + out
        gcs.close()
    finally:
        emu.terminate()
        emu.communicate(timeout=20)
    r = subprocess.run([sys.executable, "-m", "remote_pc", "mavlink", "/dev/null", "--to",
                        "udpout:127.0.0.1:99999"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    r = subprocess.run([sys.executable, "-m", "remote_pc", "mavlink", "/dev/nope/x"],
                       cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 3 and len(r.stderr.strip().splitlines()) == 1


def test_mavproxy_headless_as_the_ground_station(tmp_path):
    """MAVProxy (PyPI mavproxy, --daemon --non-interactive) connects to the bridge on the
    emulator, detects the vehicle, and logs its telemetry (read back with pymavlink)."""
    exe = os.path.join(os.path.dirname(sys.executable), "mavproxy.py")
    assert os.path.exists(exe), "mavproxy is a dev dependency (pyproject.toml)"
    port = free_udp_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    emu = subprocess.Popen([sys.executable, "-m", "remote_pc", "emulate", "--pty",
                            "--duration", "40", "--speed", "2"], cwd=REPO, env=env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        path = emu.stdout.readline().strip()
        br = subprocess.Popen([sys.executable, "-m", "remote_pc", "mavlink", path, "--to",
                               "udpout:127.0.0.1:%d" % port, "--duration", "14"], cwd=REPO,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        tlog = str(tmp_path / "mav.tlog")
        mp = subprocess.Popen([exe, "--master=udpin:127.0.0.1:%d" % port, "--daemon",
                               "--non-interactive", "--default-modules=", "--logfile=" + tlog,
                               "--state-basedir=" + str(tmp_path)],
                              cwd=str(tmp_path), env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
        out, err = br.communicate(timeout=40)      # the bridge ends after its --duration
        mp.terminate()                             # (a daemon MAVProxy runs until stopped)
        text = mp.communicate(timeout=20)[0]
    finally:
        emu.terminate()
        emu.communicate(timeout=20)
    assert "Detected vehicle 1:1" in text and "online system 1" in text, text[-2000:]
    assert br.returncode == 0 and "ground station 255/" in out, err + out   # its HEARTBEATs
    log = mavutil.mavlink_connection(tlog)
    seen = set()
    while True:
        m = log.recv_match()
        if m is None:
            break
        if m.get_srcSystem() == 1:
            seen.add(m.get_type())
    for t in ("HEARTBEAT", "SYS_STATUS", "ATTITUDE", "DISTANCE_SENSOR", "RADIO_STATUS"):
        assert t in seen, (t, sorted(seen))
