"""Companion-computer constants: every value with its unit and source.

CPython only (the companion is a Linux board).  Sources: the 2015 DTU report
(section numbers) and the report author's public code as quoted in
``../shared/data/odroiddrone/README.md``; "ours" marks values we chose/tuned.
"""
import math

# ---- camera (PS3 Eye, 640 x 480; calibration from the report's code) ------
IMG_W = 640                    # [px]
IMG_H = 480                    # [px]
FX = 411.1170                  # [px] focal length x (README / report code)
FY = 409.9516                  # [px] focal length y
CX = 300.8859                  # [px] principal point x (o_x, eq. 3.5)
CY = 222.5206                  # [px] principal point y (o_y)
K1 = -0.3453                   # [-] radial distortion, r term (eq. 3.7 corrected)
K2 = 0.1012                    # [-] radial distortion, r^2 term
T1 = -0.0003                   # [-] tangential distortion t1 (eq. 3.8)
T2 = 0.0014                    # [-] tangential distortion t2
UNDISTORT_ITERS = 8            # [-] Gauss-Newton iterations (§3.1.2; ours: 8 reach <1e-6 px)

# camera<->IMU: the report's code writes (w,x,y,z) = (0, .7071, .7071, 0) (JPL).
# A half-turn is its own inverse and JPL/Hamilton give the same matrix for a
# half-turn, so R_CI = 2 n n^T - I with n = (1,1,0)/sqrt2 in every convention.
R_CI = ((0.0, 1.0, 0.0),
        (1.0, 0.0, 0.0),
        (0.0, 0.0, -1.0))      # [-] maps IMU-frame vectors to camera frame
C_P_I = (0.0, -0.044, -0.037)  # [m] IMU origin in camera coordinates (report code "C_p_I")
IMAGE_DELAY = 0.040            # [s] stamp - exposure (README: 33 ms frame + 7 ms);
                               #     re-estimated from data in companion.conventions

# ---- feature tracking (§3.2, §5.2.1) -----------------------------------------
N_OPTIMAL = 50                 # [-] target feature count (§5.2.1)
ROI_FRACTION = 0.25            # [-] detection window side / image side (§5.2.1)
DISCARD_P = 1.0 / 17.0         # [-] per-feature random discard probability (report's code;
                               #     the text says 1/3 -- see docs/companion.md)
GFTT_QUALITY = 0.01            # [-] Shi-Tomasi quality level (ours)
GFTT_MIN_DIST = 10.0           # [px] minimum corner distance (ours)
GFTT_BLOCK = 3                 # [px] structure-tensor window (OpenCV default)
LK_WIN = 31                    # [px] LK window side (issue: 31)
LK_LEVELS = 3                  # [-] pyramid levels (issue: 3)
LK_MAX_ITERS = 10              # [-] LK iteration bound (ours; "bounded iterations", §3.2.3)
LK_EPS = 0.03                  # [px] LK convergence threshold (ours)
LK_MAX_ERR = 40.0              # [-] reject tracks with larger LK residual (ours)
MIN_TEXTURE = 0.5              # [-] smaller structure-tensor eigenvalue over the LK window above the
                               #     white-noise part, in units of it (companion.tracking; ours: on
                               #     rendered climbs over bare floor, tracks below 0.5 reported ~45 %
                               #     of the true motion, those above it erred < 1 px; docs/companion.md)
MASK_CORNER = None             # optional (x0, y0, x1, y1) [px] region never used (vehicle in view)

# ---- similarity RANSAC (§3.3, report code) ----------------------------------
RANSAC_TRIALS = 20             # [-] 2-point trials (report's code)
RANSAC_THRESH = 0.01           # [m] MSAC inlier threshold on the ground plane (ours)

# ---- EKF noise (ours, tuned on the real log; report gives no numbers) --------
GRAVITY = 9.81                 # [m/s^2]
SIGMA_GYRO = 0.02              # [rad/s/sqrt(Hz)] gyro white noise density
SIGMA_ACC = 0.3                # [m/s^2/sqrt(Hz)] accel white noise density (vibration)
SIGMA_WG = 2e-4                # [rad/s^2/sqrt(Hz)] gyro-bias random walk
SIGMA_WA = 2e-3                # [m/s^3/sqrt(Hz)] accel-bias random walk
# initial uncertainty after initialising at rest (companion.ekf.rest_covariance)
SIGMA_BA0_XY = 0.29            # [m/s^2] horizontal accelerometer bias: MPU-9250 zero-g initial tolerance
                               #     +-60 mg (datasheet table 2) taken as 2 sigma
SIGMA_BA0_Z = 0.05             # [m/s^2] along gravity (scale and bias of the z axis; ours, range-fixed)
SIGMA_YAW0 = 0.01              # [rad] heading at start (the world is defined by it; ours)
SIGMA_BG0 = 5e-4               # [rad/s] gyro bias after the rest average: Allan white noise
                               #     4e-4 rad/s/sqrt(Hz) / sqrt(5 s) = 2e-4, plus the 1e-3 start-to-end
                               #     rest change over 59 s scaled to a 15-s flight phase (ours)
SIGMA_RANGE = 0.015            # [m] ultrasonic noise (report §2.3, eq. 2.48)
CHI2_1 = 3.841458821           # [-] chi2inv(0.95, 1) (§2.3.1, report code table)
CHI2_3 = 7.814727903           # [-] chi2inv(0.95, 3)
CHI2_2_99 = 9.210340372        # [-] chi2inv(0.99, 2): per-feature MSAC inlier test (normalised residual)
PIXEL_SIGMA = 0.9              # [px] per-axis tracking noise of a feature (LK); fitted by
                               #     companion.calibration on the real flight (robust residual
                               #     scale of the homography fit: 0.8-0.9 px) -- the image-update
                               #     covariance is propagated from it (docs)
SIGMA_VO_THETA = 0.01          # [rad] image-update rotation noise (ours)
SIGMA_VO_T = 0.004             # [m] image-update translation noise (ours)
VO_GATE_SCALE = 1.0            # [-] multiplies chi2inv(0.95, 3) for the image update (ours)
REACQUIRE_AFTER = 3            # [-] consecutive chi2-rejected image updates after which the
                               #     velocity is reopened (ekf._reopen_velocity; ours)
REACQUIRE_SIGMA_V = 1.0        # [m/s] velocity 1-sigma it is reopened to (ours: indoor flight < 1.5 m/s)
RANGE_REACQUIRE_AFTER = 10     # [-] consecutive chi2-rejected range readings after which the height
                               #     is reopened (ekf.update_range; ours: 0.1 s of the real 97 Hz echo)
MIN_INLIERS = 8                # [-] fewer RANSAC inliers -> skip the image update (ours)
MIN_HEIGHT_VO = 0.15           # [m] camera height below which the image update is skipped
                               #     (on the ground the PS3 Eye is out of focus; ours)
GROUND_HEIGHT = 0.12           # [m] IMU height below which the vehicle is taken as standing
                               #     on the ground -> zero-velocity update (ours; rest reads 0.072 m)
RANGE_NO_READING = -0.0565     # [m] log value meaning "no echo this sample" (README)
RANGE_MIN = 0.02               # [m] plausible ultrasonic range (PING datasheet ~2 cm..3 m)
RANGE_MAX = 3.0                # [m]
DEG = math.pi / 180.0
