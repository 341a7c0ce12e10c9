"""The flight-controller tick composed end to end on scripted input streams."""
import math

from testkit.fc_rig import Rig, motors_all, G
from fc_firmware import supervisor
from fc_firmware import supervisor_states
from fc_firmware import params
from protocol import radio
from protocol import spi


def test_disarmed_motors_exactly_zero_and_no_arm_without_command():
    r = Rig()
    for _ in range(3000):
        m = r.tick()
        assert motors_all(m, 0.0)
    assert r.fc.sup.state in (supervisor_states.S_DISARMED, supervisor_states.S_READY)


def test_arm_after_bias_settled_spins_motors_below_hover_on_ground():
    r = Rig()
    r.imu[3] = 0.01            # gyro bias [rad/s] to be learnt while disarmed
    r.settle_bias()
    assert abs(r.fc.bias.bias[0] - 0.01) < 1e-3
    assert r.fc.sup.state == supervisor_states.S_READY
    r.arm()
    assert r.fc.sup.state == supervisor_states.S_ARMED
    m = r.run(40)
    hover = params.VEH_U_HOVER
    for v in m:
        # armed on the ground with the stick centred: spinning, but below hover thrust
        assert 0.0 < v < hover


def test_climb_stick_raises_thrust_above_hover():
    r = Rig()
    r.settle_bias()
    r.arm()
    r.cmd.alt_rate = 1.0
    m = r.run(80)
    assert sum(m) / 4.0 > params.VEH_U_HOVER


def _flying_rig(t0_us=0):
    r = Rig(t0_us=t0_us)
    r.settle_bias()
    r.arm()
    r.range_m = 0.5           # the ultrasonic says 0.5 m: the KF moves up
    r.cmd.alt_rate = 0.3
    for _ in range(2000):
        r.tick()
        if r.fc.sup.state == supervisor_states.S_FLYING:
            break
    assert r.fc.sup.state == supervisor_states.S_FLYING, supervisor_states.STATE_NAMES[r.fc.sup.state]
    r.cmd.alt_rate = 0.0
    r.run(40)
    return r


def test_deadman_cuts_within_one_tick_of_timeout_across_tick_wrap():
    # start 1 s before the 2**30 us wrap so the timeout straddles it
    r = _flying_rig(t0_us=(1 << 30) - 4000000)
    r.run(8 * 50)             # let the wrap approach
    r.radio_on = False
    last = r.last_cmd_tick
    cut_tick = None
    for _ in range(400):
        m = r.tick()
        if motors_all(m, 0.0):
            cut_tick = r.k - 1
            break
    assert cut_tick is not None
    # in whole ticks: timeout 0.5 s = 200 ticks; the cut may come at most one tick later
    n_timeout = int(params.DEADMAN_TIMEOUT_S * 400 + 0.5)
    assert n_timeout <= cut_tick - last <= n_timeout + 1, cut_tick - last
    # stays off, even when the link returns, until the pilot re-arms
    r.radio_on = True
    for _ in range(400):
        assert motors_all(r.tick(), 0.0)
    r.cmd.arm = False
    r.run(16)
    r.cmd.arm = True
    r.cmd.alt_rate = 0.0
    r.run(16)
    assert r.fc.sup.motors_enabled


def test_kill_cuts_at_once_from_flight():
    r = _flying_rig()
    r.cmd.kill = True
    r.extra_radio = []
    # the next command packet carries the kill: motors are 0.0 in that very tick
    while r.k % 8 != 0:
        r.tick()
    m = r.tick()
    assert motors_all(m, 0.0)
    assert r.fc.sup.state == supervisor_states.S_KILLED


def test_corrupted_packets_never_arm_or_move_motors():
    r = Rig()
    r.settle_bias()
    cmd = radio.Command()
    cmd.arm = True
    good = radio.append_status(radio.encode_command(cmd), -60.0, 10)
    r.radio_on = True
    for k in range(600):
        bad = bytearray(good)
        bad[4 + (k % 8)] ^= 1 << (k % 8)     # a flipped bit: the CC1101 clears CRC_OK
        bad[-1] &= 0x7F
        r.extra_radio = [bad, b"", b"\xff" * 70, bytes(3)]
        m = r.tick()
        assert motors_all(m, 0.0)
    assert not r.fc.sup.motors_enabled
    assert r.fc.radio_rx_bad > 0


def test_nan_imu_never_reaches_a_motor_and_a_failed_imu_cuts():
    r = _flying_rig()
    r.imu[0] = float("nan")
    seen = []
    for _ in range(params.IMU_FAULT_TICKS + 4):
        m = r.tick()
        for v in m:
            assert v == v and 0.0 <= v <= 1.0
        seen.append(motors_all(m, 0.0))
    assert seen[-1]
    assert r.fc.sup.counts[supervisor.EV_SENSOR_FAULT] == 1
    assert not r.fc.sup.motors_enabled
    r.imu[0] = 0.0             # the IMU recovers: motors stay off until re-armed
    for _ in range(100):
        assert motors_all(r.tick(), 0.0)


def test_spi_up_frame_carries_the_estimate():
    r = Rig()
    r.imu = [0.0, 4.9, 8.5, 0.0, 0.0, 0.0]     # tilted about x by atan2(4.9, 8.5) = 30 deg
    r.run(400)       # the attitude starts from the first sample's gravity direction
    up = spi.decode_up(r.fc.spi_tx)
    assert up is not None
    q = r.fc.att.q
    for i in range(4):
        assert abs(up.q[i] - q[i]) <= 1.0 / 16384.0
    roll = 2.0 * math.atan2(up.q[1], up.q[0])
    assert abs(roll - math.atan2(4.9, 8.5)) < 0.02
    assert abs(up.z - r.fc.kf.altitude) <= 0.001
    assert abs(up.battery_v - 11.1) <= 0.001


def test_telemetry_every_fifth_command_decodes_at_the_remote():
    r = Rig()
    dec = radio.RadioDecoder(radio.REMOTE_ADDR)
    got = []
    for _ in range(8 * 20):
        r.tick()
        for pkt in r.fc.radio_tx:
            t = dec.decode(radio.append_status(pkt, -70.0, 20))
            assert t is not None
            got.append((t.battery_v, t.fc_heard, t.cmd_seq))
    assert len(got) == 20 // radio.TELEMETRY_EVERY
    assert abs(got[-1][0] - 11.1) < 0.001 and got[-1][1]


def test_telemetry_carries_the_supervisor_state():
    # the packet the tick sends says what the supervisor is doing (one place: outputs.py)
    r = _flying_rig()
    dec = radio.RadioDecoder(radio.REMOTE_ADDR)

    def last_telemetry(n):
        t = None
        for _ in range(n):
            r.tick()
            for pkt in r.fc.radio_tx:
                t = dec.decode(radio.append_status(pkt, -70.0, 20))
                t.seq_then = r.fc.cmd.seq      # the last command accepted when it was sent
        return t
    t = last_telemetry(8 * 6)
    assert t.armed and not t.failsafe and not t.kill and not t.companion_active
    assert t.input_source == 0 and t.cmd_seq == t.seq_then
    r.cmd.kill = True
    t = last_telemetry(8 * 6)
    assert r.fc.sup.state == supervisor_states.S_KILLED
    assert t.kill and not t.armed and not t.companion_active


def _f32(x):
    import struct
    return struct.unpack("<f", struct.pack("<f", x))[0]


def test_telemetry_is_encoded_ahead_on_a_quiet_tick():
    # docs/firmware.md "Telemetry ahead": the packet is encoded on the quiet ticks
    # (no command, no slow group, no range update) while the next command is the
    # one answered; the command tick rewrites only its discrete bytes.  So the
    # discrete fields say what the FC knows on the send tick, the analogue ones
    # what it estimated on the last quiet tick before it.
    r = _flying_rig()
    fc = r.fc
    kf = fc.kf
    fc.overruns = 261                   # as the board layer counts them (telemetry version 3)
    dec = radio.RadioDecoder(radio.REMOTE_ADDR)
    sent = 0
    quiet = None            # (tick, gz, z) of the last tick that encoded the packet
    for k in range(8 * 60):
        r.imu[5] = 0.002 * (k % 50)          # a yaw-rate ramp: every tick's rate differs
        buf_before = bytes(fc.tlm_buf)
        ok_before = fc.radio_rx_ok + fc.radio_rx_bad
        kf_before = kf.accepted + kf.rejected + kf.invalid_range
        r.tick()
        if fc.radio_tx:
            t = dec.decode(radio.append_status(fc.radio_tx[0], -70.0, 20))
            assert t is not None
            assert t.cmd_seq == fc.cmd.seq and t.sup_state == fc.sup.state      # this tick's
            assert t.overruns == 261 - 256
            assert quiet is not None and k - quiet[0] <= 4, (k, quiet)
            assert t.gz == _f32(quiet[1]) and t.gz != _f32(fc._gyro[2])          # the quiet tick's
            assert abs(t.z - quiet[2]) <= 0.0005
            sent += 1
            quiet = None
        elif bytes(fc.tlm_buf) != buf_before:
            # encoded ahead on this tick: never on a command, slow-group or range tick
            assert fc.radio_rx_ok + fc.radio_rx_bad == ok_before, k
            assert kf.accepted + kf.rejected + kf.invalid_range == kf_before, k
            assert fc._az_n != 0, k                 # the slow group did not consume the sums
            quiet = (k, fc._gyro[2], kf.altitude)
    assert sent == 60 // radio.TELEMETRY_EVERY


def test_telemetry_ahead_is_refreshed_while_the_answered_command_is_late():
    # commands lost for 60 ticks just before the answered one: the packet encoded
    # ahead is encoded again every TLM_REFRESH_TICKS quiet ticks, so what finally
    # goes out is at most about one refresh period old
    r = _flying_rig()
    fc = r.fc
    while not (fc._cmds_since_tlm == radio.TELEMETRY_EVERY - 1 and r.k % 8 == 1):
        r.tick()
    r.radio_on = False
    built = []
    for k in range(60):
        before = bytes(fc.tlm_buf)
        r.tick()
        assert not fc.radio_tx
        if bytes(fc.tlm_buf) != before:
            built.append(k)
    assert len(built) >= 60 // params.TLM_REFRESH_TICKS - 1, built
    gaps = [b - a for a, b in zip(built, built[1:])]
    assert max(gaps) <= params.TLM_REFRESH_TICKS + 2, gaps     # a refresh may wait for a quiet tick
    r.radio_on = True
    for k in range(8):
        r.tick()
        if fc.radio_tx:
            break
    assert fc.radio_tx and 60 + k - built[-1] <= params.TLM_REFRESH_TICKS + 8


def test_companion_setpoints_fly_then_loss_falls_back_to_sticks():
    r = _flying_rig()
    r.cmd.input_source = radio.INPUT_COMPANION
    d = spi.DownMsg()
    d.ax = 0.4
    d.ay = -0.2
    d.yaw_rate = 0.1
    d.z_sp = 0.6
    d.wants_control = True
    r.down = d
    r.run(40)
    assert r.fc.sup.source == supervisor.SRC_COMPANION
    assert abs(r.fc.sp.ax_sp - 0.4) < 1e-3 and abs(r.fc.sp.ay_sp + 0.2) < 1e-3
    assert abs(r.fc.sp.z_sp - 0.6) < 1e-3
    r.down = None              # SPI dies
    n = 0
    while r.fc.sup.source == supervisor.SRC_COMPANION:
        r.tick()
        n += 1
        assert n < 200
    assert abs(n * 0.0025 - params.COMPANION_TIMEOUT_S) <= 0.0025 + 1e-9
    assert r.fc.sup.motors_enabled           # still flying, on the sticks, holding altitude
    r.run(params.SLOW_EVERY)                      # the slow rate group picks the new set-point
    assert r.fc.sp.ax_sp == 0.0 or abs(r.fc.sp.ax_sp) < 1e-9
    assert abs(r.fc.sp.z_sp - r.fc.kf.altitude) < 0.05


def test_measured_dt_is_clamped_and_every_integrator_follows_it():
    # a board passes the period it measured (ticks_diff): a missed data-ready edge or a
    # glitch must never become a zero, negative or huge step
    r = Rig()
    fc = r.fc
    for dt, want in ((0.0026, 0.0026), (1e-6, params.DT_MIN_S), (-1.0, params.DT_MIN_S),
                     (float("nan"), params.DT_MIN_S), (0.5, params.DT_MAX_S), (float("inf"), params.DT_MAX_S),
                     (params.DT, params.DT)):
        fc.step(r.now, 0.0, 0.0, G, 0.0, 0.0, 0.0, True, None, (), None, 11.1, 1.5, dt)
        assert fc.dt == want and fc.att.sample_period == want, dt


def test_companion_altitude_setpoint_is_bounded_like_the_sticks():
    # a companion asking for 10 m (or -5 m) gets at most FC_Z_SP_ABOVE_M above (FC_Z_SP_BELOW_M
    # below) the estimate, and never more than FC_Z_SP_MAX_M
    r = _flying_rig()
    r.cmd.input_source = radio.INPUT_COMPANION
    d = spi.DownMsg()
    d.wants_control = True
    d.z_sp = 10.0
    r.down = d
    r.run(40)
    fc = r.fc
    assert fc.sup.source == supervisor.SRC_COMPANION
    z = fc.kf.altitude
    assert fc.sp.z_sp <= min(z + params.FC_Z_SP_ABOVE_M, params.FC_Z_SP_MAX_M) + 1e-6
    assert fc.sp.z_sp >= z + params.FC_Z_SP_ABOVE_M - 0.05     # it does climb, at the bound
    d.z_sp = -5.0
    r.run(8)
    z = fc.kf.altitude
    assert abs(fc.sp.z_sp - (z - params.FC_Z_SP_BELOW_M)) < 0.05


def test_heavy_parts_never_share_a_tick():
    # docs/firmware.md "Rate groups": the slow group (KF predict, set-point, altitude
    # and yaw control), the range update and a command decode (with the telemetry it
    # may build) are the parts that together overran the M4F's period.  In flight with
    # commands at 50 Hz -- plus extra ones that move their phase through the 4-tick
    # cycle -- and ranges at 20 Hz: the slow group and a range update never share a
    # tick; neither runs on a command tick unless it has already waited; the slow
    # group still runs once per 4 ticks on average and no range is lost.
    r = Rig()
    r.settle_bias()
    r.arm()
    fc = r.fc
    kf = fc.kf
    n = 4000
    slow_runs = ranges_in = ranges_fused = 0
    slow_waited = False
    range_wait = 0
    for k in range(n):
        if k % 37 == 5:
            c = radio.Command()
            c.seq = (r.cmd.seq + 1) & 0xFF
            r.cmd.seq = c.seq
            c.arm = True
            r.extra_radio.append(radio.append_status(radio.encode_command(c), -60.0, 10))
        cmd_tick = (r.radio_on and r.k % 8 == 0) or bool(r.extra_radio)
        if r.k % r.range_every == 0:
            ranges_in += 1
        due = fc._slow_due or (fc.ticks + 1) % 4 == 0
        pending_range = fc._range is not None
        seen = kf.accepted + kf.rejected + kf.invalid_range
        r.tick()
        slow = fc._az_n == 0                     # the KF predict consumed the ticks' sum
        fused = kf.accepted + kf.rejected + kf.invalid_range != seen
        if slow:
            slow_runs += 1
            assert not fused, k
            assert not cmd_tick or slow_waited, k
            slow_waited = False
        elif due:
            slow_waited = True
        if fused:
            ranges_fused += 1
            assert not cmd_tick or range_wait >= 2, k
            range_wait = 0
        elif pending_range and not slow:
            range_wait += 1
    assert abs(slow_runs - n // 4) <= 1, slow_runs
    assert ranges_in - ranges_fused <= 1, (ranges_in, ranges_fused)
