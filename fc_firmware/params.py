"""Every firmware tunable, with its unit and its source.

Defaults are the values of the 2015 DTU report "Self-contained Autonomous
Quadrotor" (section numbers refer to it) unless a line says otherwise.
Plain module-level constants: importable under MicroPython, overridable by
passing values to the constructors that take them.
"""

# ---- timing -------------------------------------------------------------
IMU_RATE_HZ = 400.0           # [Hz] IMU sample and control tick rate (§5.2.2)
DT = 1.0 / IMU_RATE_HZ        # [s] nominal step
SLOW_EVERY = 4                # [ticks] the slow rate group (altitude estimate and control, yaw rate,
                              #   set-point selection) runs every 4th tick: 100 Hz, 33x the altitude
                              #   loop's 3 rad/s poles and 10x the yaw loop's 10 rad/s (ours; the report
                              #   runs all at the IMU rate, which a pyboard-class MCU cannot: docs/firmware.md)
TLM_AHEAD_TICKS = 5           # [ticks] telemetry ahead (docs/firmware.md "Telemetry ahead"): the packet
                              #   is encoded on the first quiet tick >= 5 ticks after the command before
                              #   the answered one (commands every 8 ticks at 50 Hz: 1-3 ticks before it
                              #   is due) ...
TLM_REFRESH_TICKS = 8         # [ticks] ... and encoded again on a quiet tick every 8 ticks while that
                              #   command is late (radio loss): its analogue fields are never older
                              #   than about one command period (ours)
DT_MIN_S = 0.5 * DT           # [s] a measured step is clamped to [DT_MIN_S, DT_MAX_S] (ours: a
DT_MAX_S = 2.0 * DT           #   missed or doubled data-ready edge, never a zero or huge step)
GRAVITY = 9.81                # [m/s^2] standard gravity used by the firmware
GC_MARGIN_BYTES = 16384       # [bytes] the board loop collects after a tick when less than this is
                              #   free, so an automatic collection never lands inside the tick (ours;
                              #   > 2 ticks of allocation on a float32 REPR_A port; docs/firmware.md)

# ---- attitude estimation (Madgwick, §5.3.4) -----------------------------
# (section owned by the estimator module)
MADGWICK_BETA = 0.033         # [rad/s] gradient gain flown by the firmware.  The report (§5.3.4) names the
                              #   Madgwick IMU filter but prints no beta; 0.033 is Madgwick (2010)'s value for
                              #   the IMU filter.  Chosen over the C code's 0.1 because on a quadrotor the
                              #   accelerometer sees the thrust direction during sustained acceleration and the
                              #   normalised gradient step drifts the estimate at beta rad/s toward it: 1.9 deg/s
                              #   instead of 5.7 deg/s (measured in the simulator, docs/estimators.md)
MADGWICK_BETA_FLIGHT = 0.01  # [rad/s] beta while the motors run (ours).  Madgwick's rule beta = sqrt(3/4)*(gyro
                              #   error) gives < 0.01 for a bias-corrected MPU9250 (residual < 0.5 deg/s); a
                              #   smaller beta bounds the drift toward the thrust direction during accelerated
                              #   flight to 0.6 deg/s (measured in the simulator, docs/estimators.md)
MADGWICK_BETA_PAPER_IMU = 0.033  # [rad/s] beta Madgwick (2010) used for the IMU filter (MARG: 0.041); BROAD benchmarks
MADGWICK_BETA_C_CODE = 0.1    # [rad/s] betaDef of Madgwick's own C code (the other common default)
GYRO_BIAS_TAU_S = 1.0         # [s] low-pass time constant of the disarmed gyro-bias estimate (§5.3.4
                              #   gives the method, not the value; ours: the report's own flight log
                              #   sits only ~5 s on the ground before the motors start)
GYRO_BIAS_SETTLE_TAUS = 4.0   # [1] settled only after this many time constants of continuous stillness
                              #   (first-order residual e^-4 = 1.8 % of the first-sample error; ours)
GYRO_BIAS_STILL_STD = 0.02    # [rad/s] per-axis gyro std (EWMA over tau) above which the vehicle counts as
                              #   moving; MPU9250 noise ~0.1 deg/s/sqrt(Hz) -> ~0.004 rad/s at 400 Hz (ours)

# ---- robust attitude mode (beyond the report; fc_firmware/robust_attitude.py) ----
# (section owned by the robust-attitude module; reasons in docs/robust_attitude.md)
ATTITUDE_MODE = "madgwick"    # [-] "madgwick" (report §5.3.4, default) or "robust" (issue 11)
ROBATT_TAU_ACC = 2.5          # [s] inertial low-pass of the specific force (stage 1); ours: error budget
                              #   dv/(g e tau) vs 2 tau b_res balanced for dv ~1 m/s, b_res ~0.15 deg/s
ROBATT_TAU_CORR = 2.5         # [s] pull of q toward the filtered gravity (stage 2); = TAU_ACC: critically
                              #   damped 2nd-order inertial low-pass (ours)
ROBATT_TAU_BIAS = 25.0        # [s] in-motion bias (normalised LMS) time constant once a bias is known; ours:
                              #   loop poles all real (critical at ~16.9 s for the 2.5 s stages; docs)
ROBATT_TAU_BIAS_INIT = 12.5   # [s] the same before any bias is known (no rest yet, bias0 zero): the
                              #   uncertainty is the gyro's zero-rate offset, so a faster loop (damping
                              #   0.81; stable for > 1.25 s) pays off (ours, docs)
ROBATT_TAU_REST_BIAS = 2.0    # [s] rest bias: running mean over the first 2 s of a rest, then low-pass
                              #   (ours; gyro noise averaged over ~800 samples at 400 Hz)
ROBATT_TAU_REST_ACC = 0.5     # [s] both low-pass stages while at rest (no linear acceleration; ours)
ROBATT_REST_TH_GYRO = 0.035   # [rad/s] rest: |gyro - bias| below 2 deg/s (ours; ~10x MPU9250 gyro noise per sample)
ROBATT_REST_TH_GYRO_INIT = 0.087  # [rad/s] same until a first bias is learnt: MPU9250 initial zero-rate
                              #   offset tolerance +-5 deg/s (datasheet)
ROBATT_REST_TH_ACC = 0.5      # [m/s^2] rest: |acc - inertial low-pass| below (ours; ~10x MPU9250 noise)
ROBATT_REST_MIN_T = 1.5       # [s] rest conditions held this long before the bias is learnt (ours)
ROBATT_GYRO_SAT = 34.0        # [rad/s] |gyro axis| at or above = saturated (MPU9250 +-2000 deg/s = 34.9)
ROBATT_ACC_SAT = 156.0        # [m/s^2] |acc axis| at or above = saturated (MPU9250 +-16 g = 156.9)

# ---- altitude Kalman filter (§2.3, §5.3.5) ------------------------------
# (section owned by the altitude KF module)
ALT_KF_SIGMA_A = 0.1          # [m/s^2] std of the vertical accelerometer noise per IMU sample (§2.3 eq. 2.46)
ALT_KF_SIGMA_WA = 0.1         # [m/s^3] std of the accel-bias rate, held constant over one IMU step;
                              #   bias increment per step has std SIGMA_WA*dt (§2.3 eq. 2.47, model in docs/altitude_kf.md)
ALT_KF_SIGMA_H = 0.015        # [m] std of the ultrasonic range noise (§2.3 eq. 2.48)
ALT_KF_RANGE_RATE_HZ = 20.0   # [Hz] nominal ultrasonic range rate (§2.3; team brief)
ALT_KF_P0_ALT = 1.0           # [m^2] initial altitude variance (§2.3 eq. 2.50: 1^2)
ALT_KF_P0_VEL = 1.0           # [(m/s)^2] initial velocity variance (§2.3 eq. 2.50: 1^2)
ALT_KF_P0_BIAS = 0.25         # [(m/s^2)^2] initial accel-bias variance. Ours: (0.5 m/s^2)^2. The report's
                              #   eq. 2.50 uses 0; with the gate on, that diverges for a bias >= 0.2 m/s^2
                              #   (measured, docs/altitude_kf.md); pass p0_bias=0.0 for the report's setup
ALT_KF_GATE_CHI2 = 3.841458820694124  # [-] chi^2 inverse CDF, 1 DOF, p=0.95 (§2.3.1 eq. 2.54; scipy.stats.chi2.ppf(0.95, 1))
ALT_KF_STEP_OUTLIERS = 10     # [count] consecutive gated ranges that declare a ground step (§2.3.2 gives no
                              #   number; ours: 0.5 s at 20 Hz, far beyond sparse spikes)
ALT_KF_STEP_VAR = 10.0        # [m^2] altitude variance set on a ground step (§2.3.2 "predefined large value";
                              #   ours: (3.16 m)^2 covers the PING's 3 m range, gamma < 1 for any real range)
ALT_KF_ACC_LIMIT = 160.0      # [m/s^2] |acc_z_world| accepted by predict (ours: > MPU9250 16 g full scale)
ALT_KF_DT_MAX = 1.0           # [s] largest dt accepted by predict (ours: sanity bound, 400 ticks at 400 Hz)
ALT_KF_RANGE_LIMIT = 20.0     # [m] |range| accepted by update (ours: sanity bound, PING reads 0.02-3 m)

# ---- plant model the control design rests on (§5.3.1) -------------------
# (section owned by the control-law modules)
# Body frame I: x forward, y left, z up (thrust); motors M1 (+lx,+ly), M2 (-lx,+ly),
# M3 (-lx,-ly), M4 (+lx,-ly) (§5.3.1 eq. 5.1).  Values: team "shared nominal vehicle".
VEH_MASS = 0.65               # [kg] take-off mass (report §5.3 ~0.65 kg; team nominal vehicle)
VEH_G_F = 3.4                 # [N] thrust of one motor at u = 1, F_i = G_F*u_i (report §5.3.1; team nominal)
VEH_L_X = 0.105               # [m] motor x offset from the COM (eq. 5.1; ours: 30x35 cm frame, caged 5" props)
VEH_L_Y = 0.080               # [m] motor y offset from the COM (eq. 5.1; ours, as above)
VEH_TAU_M = 0.05              # [s] rotor spin-up time constant, first order (eq. 5.15; ours, plausible 5" prop)
VEH_G_TAU = 0.016             # [m] drag torque per thrust, tau_i = +-G_tau*F_i (eq. 5.7; ours, plausible)
VEH_I_XX = 0.0045             # [kg m^2] inertia about body x (eq. 5.10; ours, plausible)
VEH_I_YY = 0.0050             # [kg m^2] inertia about body y (ours)
VEH_I_ZZ = 0.0085             # [kg m^2] inertia about body z (ours)
# Static gains from a mixer input to the axis acceleration (eq. 5.19, 5.38):
VEH_G_ROLL = 4.0 * VEH_G_F * VEH_L_Y / VEH_I_XX    # [rad/s^2 per unit u_roll] = 241.8 (eq. 5.19)
VEH_G_PITCH = 4.0 * VEH_G_F * VEH_L_X / VEH_I_YY   # [rad/s^2 per unit u_pitch] = 285.6 (eq. 5.19)
VEH_G_YAW = 4.0 * VEH_G_F * VEH_G_TAU / VEH_I_ZZ   # [rad/s^2 per unit u_yaw] = 25.6 (eq. 5.19)
VEH_G_Z = 4.0 * VEH_G_F / VEH_MASS                 # [m/s^2 per unit u_z] = 20.9 (eq. 5.38)
VEH_U_HOVER = VEH_MASS * GRAVITY / (4.0 * VEH_G_F) # [-] hover command m g/(4 G_F) = 0.469 (eq. 5.37)

# ---- attitude / altitude / yaw control (§5.3.6) --------------------------
# (section owned by the control-law modules)
# The report prints no gains; one tuning parameter omega per axis (eq. 5.30, 5.39).
# k0 = w^3, k1 = 3 w^2, k2 = 3 w; g1 = max(k2*tau_M, 1), g2 = 1 - 1/g1 (docs/control.md).
CTRL_OMEGA_ROLL = 12.0        # [rad/s] roll closed-loop triple pole (ours; k2*tau_M = 1.8 > 1 -> lag hidden)
CTRL_OMEGA_PITCH = 12.0       # [rad/s] pitch closed-loop triple pole (ours; same)
CTRL_RATE_LIM_RP = 3.0        # [rad/s] |roll/pitch rate set-point| (stage-1 saturation; ours, well below
                              #   the MPU9250 2000 deg/s range, §5.3.6 "avoid saturating gyro measurements")
CTRL_ACC_LIM_RP = 40.0        # [rad/s^2] |roll/pitch angular-acceleration set-point| (stage-2 saturation; ours)
CTRL_U_LIM_RP = 0.3           # [-] |u_roll|, |u_pitch| (stage-3 saturation; ours; >= g1*ACC_LIM/G = 0.30/0.25)
CTRL_TILT_MAX = 0.5236        # [rad] largest commanded tilt, 30 deg -> |a_xy sp| <= g*tan(30 deg) = 5.66 m/s^2 (ours)
CTRL_OMEGA_Z = 3.0            # [rad/s] altitude closed-loop pole (ours; k2*tau_M = 0.45 < 1 -> g1 = 1, g2 = 0)
CTRL_VZ_LIM = 1.0             # [m/s] |climb-rate set-point| (stage-1 saturation; ours, indoor)
CTRL_AZ_LIM = 3.0             # [m/s^2] |vertical acceleration set-point| (stage-2 saturation; ours)
CTRL_UZ_MAX = 1.0             # [-] largest collective command u_z after tilt correction (stage-3 saturation)
CTRL_COS_TILT_MIN = 0.7071    # [-] tilt correction 1/max(cos(tilt), this) <= 1.414 (ours: 45 deg)
CTRL_YAW_KP = 0.2             # [1/(rad/s)] yaw-rate P: tau*s^2 + s + G_yaw*Kp -> zeta 0.99, wn 10 rad/s (ours)
CTRL_YAW_KI = 0.3             # [1/rad] yaw-rate I, removes a static yaw torque (report §5.3.6 "Yaw Rate"; ours)
CTRL_YAW_KD = 0.0             # [s] yaw-rate D on the measurement (ours: P with the rotor lag is already
                              #   critically damped; the term exists and is tested)
CTRL_YAW_I_LIM = 0.05         # [-] |yaw integrator| in units of u_yaw (anti-windup; report §5.3.6)
CTRL_YAW_U_LIM = 0.15         # [-] |u_yaw| output limit (ours; 3.8 rad/s^2 of yaw authority)
CTRL_YAW_RATE_LIM = 2.0       # [rad/s] |yaw-rate set-point| accepted (ours)
CTRL_ACCEL_OBS_POLE = 40.0    # [rad/s] double pole of the angular-acceleration observer (ang_accel.py; ours)
CTRL_ACCEL_DIFF_TC = 0.01     # [s] low-pass time constant of the filtered gyro derivative (ang_accel.py; ours)

# ---- mixer (§5.3.2) -------------------------------------------------------
# (section owned by the mixer module)
# u = M [u_roll, u_pitch, u_yaw, u_z] (eq. 5.17-5.18); M^T M = 4 I.
MIX_RP_SUM_MAX = 0.5          # [-] |u_roll| + |u_pitch| kept (scaled down beyond): the roll/pitch spread
                              #   2(|u_roll|+|u_pitch|) then fits in [0, 1] (docs/control.md, mixer)

# ---- supervisor / dead-man (§5.1.2) -------------------------------------
# (section owned by the supervisor module)
DEADMAN_TIMEOUT_S = 0.5       # [s] no valid command packet for longer than this -> motors 0.0 (§5.1.2)
COMPANION_TIMEOUT_S = 0.1     # [s] no valid SPI frame for longer -> back to sticks (issue 5 default)
IMU_FAULT_TICKS = 8           # [ticks] consecutive failed/non-finite IMU samples = IMU fault
                              #   (ours: 20 ms at 400 Hz; one bad sample is dropped, not a fault)
ARM_STICK_MAX = 0.1           # [-] arming needs the altitude-rate stick <= this (normalised, i.e.
                              #   centred or below: it commands no climb) (ours; Betaflight-style)
TAKEOFF_ALT_M = 0.10          # [m] altitude estimate above which armed -> flying (ours)
TAKEOFF_THRUST_FRAC = 0.5     # [-] ... and collective thrust >= this * m*g (ours)
LANDED_ALT_M = 0.05           # [m] altitude estimate below which flying -> landed (ours)
LANDED_THRUST_FRAC = 0.8      # [-] ... and collective thrust <= this * m*g (ours)
LANDED_HOLD_S = 0.5           # [s] both landed conditions held this long (ours)
LANDED_DISARM_S = 3.0         # [s] landed this long -> auto disarm (ours; PX4 COM_DISARM_LAND is 2 s)
VEHICLE_MASS_KG = 0.65        # [kg] nominal mass for the thrust thresholds (team brief, report §5.1)
FAILSAFE_LAND_ENABLED = False  # [-] radio loss in flight: False = cut (report §5.1.2), True = land
FAILSAFE_LAND_RATE = 0.3      # [m/s] descent rate of the optional failsafe landing (ours)
FAILSAFE_LAND_MAX_S = 8.0     # [s] failsafe landing cut after this time at the latest (ours: 2.4 m at 0.3 m/s)
EVENT_LOG_MAX = 32            # [count] failsafe events kept (kind, time); counters are not limited
# the remote's tunables are in radio_remote/params.py; the stick -> set-point mapping
# both boards apply (STICK_ALT_RATE_MAX, STICK_YAW_RATE_MAX, STICK_ACC_MAX) in mculib/stick_map.py

# ---- flight-controller tick (fc_firmware/flight_controller.py) -------------
# (section owned by the flight-controller tick)
FC_Z_SP_ABOVE_M = 0.30       # [m] z_sp - altitude <= this while the stick integrates (no wind-up; ours)
FC_Z_SP_BELOW_M = 1.00        # [m] altitude - z_sp <= this; also z_sp = altitude - this on arming, so an
                              #   armed drone on the ground commands the saturated descent (about 0.7 m g,
                              #   below the supervisor's landed-thrust threshold) until the pilot climbs (ours)
FC_Z_SP_MAX_M = 2.5           # [m] highest altitude set-point from the sticks (PING range 3 m; ours)
