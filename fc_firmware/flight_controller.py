"""The flight controller's fixed 400 Hz tick: one object owns the firmware state.

Data flows one way through ``step``:

  radio packets + SPI down frame (bytes) -> decoders -> supervisor inputs
  IMU sample -> gyro bias (while disarmed) -> attitude estimate (Madgwick or
  robust) -> angular-acceleration observer -> world-frame vertical
  acceleration (eq. 5.21) -> supervisor (state, input source) -> attitude
  control -> mixer -> supervisor gate -> motors; SPI up frame, telemetry
  packet, IRQ (outputs.py).

Two rate groups (docs/firmware.md "Rate groups"): the attitude chain above
runs every tick (400 Hz); every SLOW_EVERY-th tick (100 Hz) the slow group
runs first: the altitude KF predicts over the ticks since its last run with
their mean vertical acceleration, and the set-point (setpoint.py: sticks,
companion or failsafe descent), the altitude controller and the yaw-rate
controller compute the collective and yaw commands the mixer then holds until
the next slow tick.  A range is fused on a tick without the slow group; a tick
that decodes a command defers either by a tick (it may build telemetry).

No I/O and no clock reads: the board layer passes ``now_us`` (wrap-safe
ticks) and the raw bytes, and takes ``motors``, ``spi_tx``, ``radio_tx``
and ``irq`` after each step.
"""
from fc_firmware import params
from fc_firmware import outputs
from fc_firmware.gyro_bias import GyroBias
from fc_firmware.madgwick import Madgwick, quat_from_accel
from fc_firmware.altitude_kf import AltitudeKF, acc_z_world
from fc_firmware.ang_accel import AngAccelObserver
from fc_firmware.attitude_control import AttitudeController
from fc_firmware.altitude_control import AltitudeController
from fc_firmware.yaw_control import YawRateController
from fc_firmware.mixer import Mixer
from fc_firmware.setpoint import Setpoint
from fc_firmware.supervisor import Supervisor
from fc_firmware.supervisor_states import S_FLYING, S_FAILSAFE_LAND
from mculib.compat import TICKS_PERIOD, FLOAT_MAX, FLOAT_MIN
from protocol import radio
from protocol import spi

DEBUG_FIELDS = outputs.DEBUG_FIELDS

# speed aliases (read every tick: one global lookup each instead of two)
_GRAVITY = params.GRAVITY                # [m/s^2]
_THRUST_K = 4.0 * params.VEH_G_F         # [N] collective thrust per unit u_z
_TELEMETRY_EVERY = radio.TELEMETRY_EVERY
_TLM_AHEAD = params.TLM_AHEAD_TICKS
_TLM_REFRESH = params.TLM_REFRESH_TICKS
_DT_MIN = params.DT_MIN_S                # [s]
_DT_MAX = params.DT_MAX_S                # [s]
_SLOW_EVERY = params.SLOW_EVERY          # [ticks]
_encode_up = outputs.encode_up


def make_attitude_estimator(mode):
    """'madgwick' (the report's filter, default) or 'robust' (robust_attitude)."""
    if mode == "madgwick":
        return Madgwick(params.MADGWICK_BETA, params.DT)
    if mode == "robust":
        from fc_firmware.robust_attitude import RobustAttitude
        return RobustAttitude()
    raise ValueError("attitude mode must be 'madgwick' or 'robust'")


class FlightController:
    """Firmware state and one fixed step.  See module docstring.

    Inputs of ``step`` (all SI, body frame = IMU frame, z up when level):
      now_us     [us] sample time, ticks modulo ``period`` (wrap-safe)
      ax, ay, az [m/s^2] accelerometer (specific force, +g on z when level)
      gx, gy, gz [rad/s] gyro
      imu_ok     False when the IMU driver reports a failed read
      range_m    [m] new ultrasonic range in this sample, or None
      radio_rx   sequence of RX-FIFO packets received since the last tick
                 (bytes incl. the two CC1101 status bytes), may be empty
      spi_rx     bytes the companion clocked in during the last transfer, or None
      battery_v  [V], battery_a [A]
      dt         [s] the sample period the board measured (ticks_diff since the
                 previous sample), or None for the nominal 1/400 s; clamped to
                 [DT_MIN_S, DT_MAX_S] (params)
    Outputs (attributes, valid after ``step``):
      motors     list of 4 commands in [0, 1], motor order M1..M4 (mixer.py)
      spi_tx     bytearray UP frame for the next SPI transfer
      radio_tx   list of TX-FIFO packets to send now (0 or 1 telemetry packet; a
                 preallocated list: read it before the next step)
      irq        True when the interrupt line must be raised (every sample)
    """

    def __init__(self, attitude_mode=None, period=TICKS_PERIOD,
                 failsafe_land=params.FAILSAFE_LAND_ENABLED,
                 deadman_timeout_s=params.DEADMAN_TIMEOUT_S,
                 companion_timeout_s=params.COMPANION_TIMEOUT_S):
        self.dt = params.DT
        if attitude_mode is None:
            attitude_mode = getattr(params, "ATTITUDE_MODE", "madgwick")
        self.attitude_mode = attitude_mode
        self._robust = attitude_mode == "robust"
        self._rest_n = None
        self.bias = GyroBias()
        self.att = make_attitude_estimator(attitude_mode)
        self.kf = AltitudeKF(dt=params.SLOW_EVERY * params.DT)   # predicts once per slow group
        self.aobs = AngAccelObserver()
        self.att_ctrl = AttitudeController()
        self.alt_ctrl = AltitudeController()
        self.yaw_ctrl = YawRateController()
        self.mixer = Mixer()
        self.sp = Setpoint(self.dt)
        self.sup = Supervisor(period=period, failsafe_land=failsafe_land,
                              deadman_timeout_s=deadman_timeout_s,
                              companion_timeout_s=companion_timeout_s)
        self.radio_dec = radio.RadioDecoder(radio.FC_ADDR)
        self.spi_dec = spi.DownDecoder()
        # preallocated messages and buffers
        self.cmd = radio.Command()       # last accepted command
        self.down = spi.DownMsg()        # last accepted companion frame
        self.up_range = 0.0              # [m] range field of the UP frame (last valid reading)
        self.tlm = radio.Telemetry()
        self.spi_tx = bytearray(spi.XFER_LEN)
        self.tlm_buf = bytearray(radio.TELEMETRY_LEN + 1)
        self.tlm_ready = False           # tlm_buf holds a packet encoded ahead (outputs.prebuild_telemetry)
        self._no_tx = []                 # radio_tx of the ticks without telemetry (never appended to)
        self._one_tx = [self.tlm_buf]    # radio_tx of a telemetry tick
        self.radio_tx = self._no_tx
        self.irq = False
        self.motors = [0.0, 0.0, 0.0, 0.0]
        self._gyro = [0.0, 0.0, 0.0]     # [rad/s] bias-corrected
        self.thrust_n = 0.0              # [N] collective thrust command of the last tick
        self.acc_z = 0.0                 # [m/s^2] world vertical accel, gravity removed
        self._az_sum = 0.0               # [m/s^2] sum of acc_z since the slow group ran
        self._az_n = 0                   # good samples in that sum
        self._dt_sum = 0.0               # [s] their total time
        self._slow_dt = params.SLOW_EVERY * params.DT   # [s] time the last slow group covered
        self._range = None               # [m] range that arrived, not yet fused
        self._range_wait = 0             # [ticks] it waited for a tick without a command
        self._slow_due = False           # the slow group is due (every 4th tick)
        self._slow_late = False          # ... and was deferred one tick (a command to decode)
        self._u_z = 0.0                  # [-] collective and yaw commands of the slow group,
        self._u_yaw = 0.0                #     held by the mixer until it runs again
        self.ticks = 0
        self.up_seq = 0
        self.tlm_seq = 0
        self._cmds_since_tlm = 0
        self._cmd_tick = 0               # self.ticks of the last accepted command
        self._tlm_tick = 0               # self.ticks of the last telemetry encoded ahead
        self.radio_rx_ok = 0
        self.radio_rx_bad = 0
        self.spi_rx_ok = 0
        self.spi_rx_bad = 0
        self.heard = False               # a valid command has been received
        self.last_rssi_dbm = 0.0
        self.last_lqi = 0
        self.range_accepted = False
        self.battery_v = 0.0
        self.battery_a = 0.0
        self._was_enabled = False
        self._att_init = False           # attitude initialised from the first accelerometer sample
        # set by the board layer (fc_firmware/board/mcu.py) before step: when the bytes of
        # radio_rx / spi_rx arrived [us ticks]; None = now_us.  overruns: the board's count.
        self.radio_rx_us = None
        self.spi_rx_us = None
        self.overruns = 0

    # ---- inputs --------------------------------------------------------------
    def _radio(self, now_us, radio_rx):
        for pkt in radio_rx:
            m = self.radio_dec.decode(pkt, self.cmd)
            if m is None:
                self.radio_rx_bad += 1
                continue
            if self.sup.on_radio_command(now_us, m):
                self.radio_rx_ok += 1
                self.heard = True
                self.last_rssi_dbm = m.rssi_dbm
                self.last_lqi = m.lqi
                self._cmds_since_tlm += 1
                self._cmd_tick = self.ticks
            else:
                self.radio_rx_bad += 1

    # ---- one tick ------------------------------------------------------------
    def step(self, now_us, ax, ay, az, gx, gy, gz, imu_ok=True, range_m=None,
             radio_rx=(), spi_rx=None, battery_v=0.0, battery_a=0.0, dt=None):
        """Advance the firmware by one step (see class docstring)."""
        self.ticks += 1
        if dt is not None:
            self._set_dt(dt)
        self.radio_tx = self._no_tx
        if radio_rx:
            t = self.radio_rx_us
            self._radio(now_us if t is None else t, radio_rx)
        if spi_rx is not None:
            # the companion's DOWN frame (inline: every tick)
            m = self.spi_dec.decode(spi_rx, self.down)
            if m is None:
                self.spi_rx_bad += 1
            else:
                self.spi_rx_ok += 1
                t = self.spi_rx_us
                self.sup.on_companion_frame(now_us if t is None else t, m.wants_control)
        # finiteness inline (compat.isfinite without the call; the bounds in locals)
        lo = FLOAT_MIN
        hi = FLOAT_MAX
        if lo <= battery_v <= hi:
            self.battery_v = battery_v
        if lo <= battery_a <= hi:
            self.battery_a = battery_a
        sup = self.sup
        sample_good = (imu_ok is True or bool(imu_ok)) and lo <= ax <= hi and lo <= ay <= hi \
            and lo <= az <= hi and lo <= gx <= hi and lo <= gy <= hi and lo <= gz <= hi
        # ---- estimate ----
        self.range_accepted = False
        if range_m is not None:
            self._range = range_m       # fused on the next free tick
            self._range_wait = 0
        if sample_good:
            self._estimate(sup, ax, ay, az, gx, gy, gz)
        # the slow group (every 4th tick) and the range update never share a tick,
        # and neither runs on a tick that decodes a command (it may also build
        # telemetry) unless it has already waited a tick: no period carries two of
        # the heavy parts (docs/firmware.md "Rate groups")
        if self.ticks % _SLOW_EVERY == 0:
            self._slow_due = True
        slow = False
        ranged = False
        if self._slow_due:
            if not radio_rx or self._slow_late:
                slow = True
                self._slow_due = False
                self._slow_late = False
                self._altitude_predict()
            else:
                self._slow_late = True
        elif self._range is not None:
            if not radio_rx or self._range_wait >= 2:
                ranged = True
                self._range_update()
            else:
                self._range_wait += 1
        # ---- supervise (sample_good already covers the six values' finiteness) ----
        sup.update(now_us, sample_good, None, self.bias.settled, self.kf.altitude, self.thrust_n)
        enabled = sup.motors_enabled
        if enabled != self._was_enabled:
            self._motors_switched(enabled)
        # ---- set-point, control, mix ----
        if not enabled:
            self.mixer.off()
            self.thrust_n = 0.0
            self.sp.hold(self.kf.altitude)
            self.yaw_ctrl.reset()
        elif sample_good:
            if slow:
                self._slow_control(sup)
            # every tick: the attitude cascade and the mixer (inline: one call less)
            ac = self.att_ctrl
            sp = self.sp
            ac.update(self.att.q, self._gyro, self.aobs.alpha, sp.ax_sp, sp.ay_sp)
            self.mixer.mix(ac.u_roll, ac.u_pitch, self._u_yaw, self._u_z)
        # (a bad sample while enabled holds the last command: nothing new is computed)
        sup.gate(self.mixer.out, self.motors)
        # ---- outputs ----
        _encode_up(self, now_us, ax, ay, az, gx, gy, gz, range_m)
        self.irq = True
        n = self._cmds_since_tlm
        if n >= _TELEMETRY_EVERY:
            self._cmds_since_tlm = 0
            self._one_tx[0] = outputs.telemetry_packet(self)
            self.radio_tx = self._one_tx
        elif n == _TELEMETRY_EVERY - 1 and not radio_rx and not slow and not ranged:
            # a quiet tick shortly before the command that will be answered: encode
            # the packet now, the command tick patches its discrete bytes (and again
            # every TLM_REFRESH_TICKS while that command is late)
            k = self.ticks
            if k - self._cmd_tick >= _TLM_AHEAD and (not self.tlm_ready or
                                                     k - self._tlm_tick >= _TLM_REFRESH):
                self._tlm_tick = k
                outputs.prebuild_telemetry(self)
        return self.motors

    def _set_dt(self, dt):
        """The step of this sample [s], clamped; every integrator follows it."""
        if not dt >= _DT_MIN:       # (NaN too)
            dt = _DT_MIN
        elif dt > _DT_MAX:
            dt = _DT_MAX
        if dt != self.dt:
            self.dt = dt
            if self.attitude_mode == "madgwick":
                self.att.sample_period = dt

    def _estimate(self, sup, ax, ay, az, gx, gy, gz):
        """Gyro bias, attitude, angular acceleration and vertical acceleration
        from a good sample."""
        if not sup.motors_enabled:
            self.bias.update(gx, gy, gz)
        b = self.bias.bias
        g = self._gyro
        g[0] = gx - b[0]
        g[1] = gy - b[1]
        g[2] = gz - b[2]
        att = self.att
        if not self._att_init:
            # power-up: start from the gravity direction, not from level, so the
            # filter does not spend seconds converging at beta rad/s
            q0 = quat_from_accel(ax, ay, az)
            if q0 is not None and self.attitude_mode == "madgwick":
                att.reset(q0)
            self._att_init = True
        if self._robust:
            # the robust filter learns the whole gyro bias itself: feed it the raw
            # gyro and correct the rates the controllers see with its estimate
            att.update_imu(gx, gy, gz, ax, ay, az)
            rb = att.gyro_bias
            g[0] = gx - rb[0]
            g[1] = gy - rb[1]
            g[2] = gz - rb[2]
        else:
            att.update_imu(g[0], g[1], g[2], ax, ay, az)
        q = att.q
        self.aobs.update(g, self.motors)
        acc_z = acc_z_world(q[0], q[1], q[2], q[3], ax, ay, az, _GRAVITY)
        self.acc_z = acc_z
        self._az_sum += acc_z
        self._az_n += 1
        self._dt_sum += self.dt

    def _altitude_predict(self):
        """Slow group: the KF over the ticks since its last predict (their mean
        vertical acceleration, their total time: a deferred group sees 5 ticks,
        the next one 3)."""
        n = self._az_n
        if n:
            dt = self._dt_sum
            self.kf.predict(self._az_sum / n, dt)
            self._slow_dt = dt
            self._az_sum = 0.0
            self._az_n = 0
            self._dt_sum = 0.0

    def _range_update(self):
        """Fuse the range that arrived (on a tick without the slow group)."""
        kf = self.kf
        r = self._range
        self._range = None
        z_before = kf.altitude
        steps = kf.step_detections
        self.range_accepted = kf.update(r)
        self.sp.on_range(kf, z_before, steps, self.range_accepted)

    def _motors_switched(self, enabled):
        """The supervisor enabled or disabled the motors this tick."""
        if enabled:
            self.att_ctrl.reset()
            self.alt_ctrl.reset()
            self.yaw_ctrl.reset()
            self.aobs.reset()
            self._u_z = 0.0
            self._u_yaw = 0.0
            self.sp.on_arm(self.kf.altitude)
        if self.attitude_mode == "madgwick":
            # in flight the accelerometer sees the thrust direction whenever the
            # vehicle accelerates: trust the bias-corrected gyro more (docs/estimators.md)
            self.att.beta = params.MADGWICK_BETA_FLIGHT if enabled else params.MADGWICK_BETA
        elif self._robust:
            # a calm hover meets the filter's rest thresholds; rest-bias learning
            # would then absorb the slow true rotations: no rest while the motors run
            if enabled:
                self._rest_n = self.att.rest_n
                self.att.rest_n = 1 << 30
            elif self._rest_n is not None:
                self.att.rest_n = self._rest_n
        self._was_enabled = enabled

    def _slow_control(self, sup):
        """Slow group: set-point, altitude and yaw-rate control (their commands
        are held by the mixer until the group runs again)."""
        sp = self.sp
        kf = self.kf
        dt = self._slow_dt
        sp.dt = dt
        sp.select(sup, self.cmd, self.down, kf.altitude)
        self.alt_ctrl.update(kf.altitude, kf.velocity, self.acc_z - kf.bias,
                             sp.z_sp, self.att_ctrl.cos_tilt)
        st = sup.state
        landed = st != S_FLYING and st != S_FAILSAFE_LAND
        self._u_yaw = self.yaw_ctrl.update(self._gyro[2], sp.yaw_rate_sp, dt, landed)
        u_z = self.alt_ctrl.u_z
        self._u_z = u_z
        self.thrust_n = _THRUST_K * u_z

    def debug_values(self):
        """Firmware internals for logging (outputs.DEBUG_FIELDS order)."""
        return outputs.debug_values(self)
