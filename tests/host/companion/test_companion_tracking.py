"""Feature tracker economy (§5.2.1) on synthetic shifted texture."""
import cv2
import numpy as np

from companion.tracking import FeatureTracker


def _texture(seed=0):
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur((rng.random((600, 800)) * 255).astype(np.uint8), (0, 0), 2.0)
    return cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX)


def test_tracks_known_shift_and_tops_up():
    big = _texture()
    tr = FeatureTracker(seed=3)
    counts = []
    for k in range(12):
        img = np.ascontiguousarray(big[40 + 2 * k:520 + 2 * k, 60 + 3 * k:700 + 3 * k])
        res = tr.process(img)
        if k > 0:
            d = res.prev - res.cur           # content moves by (-3, -2) px per frame
            assert len(d) > 0
            assert np.abs(np.median(d, 0) - [3, 2]).max() < 0.1
        counts.append(len(tr.pts))
    assert max(counts) <= 50 + 1
    assert counts[-1] >= 30            # tops up towards N_OPTIMAL = 50


def test_seeded_rng_is_reproducible():
    big = _texture(1)
    out = []
    for _ in range(2):
        tr = FeatureTracker(seed=11)
        for k in range(4):
            tr.process(np.ascontiguousarray(big[k:480 + k, k:640 + k]))
        out.append(tr.pts.copy())
    assert np.array_equal(out[0], out[1])


def test_discard_fraction_third_drops_a_third():
    tr = FeatureTracker(seed=2, discard_fraction=1.0 / 3.0)
    pts = np.zeros((30, 2), np.float32)
    assert len(tr._discard(pts)) == 20


def test_bad_image_rejected():
    tr = FeatureTracker()
    for bad in (np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4), np.float32)):
        try:
            tr.process(bad)
        except ValueError:
            continue
        raise AssertionError("expected ValueError")


def test_pipeline_step_on_rendered_images_recovers_translation():
    # a synthetic downward camera over a textured floor: the pipeline entry
    # that the simulator will use (image + timestamp + IMU samples)
    from companion.camera import Camera
    from companion.pipeline import VisualOdometry
    cam = Camera(k1=0.0, k2=0.0, t1=0.0, t2=0.0)
    tex = _texture(5)
    R_cb = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1.0]])   # looking straight down
    h = 0.5
    scale = 400.0                                            # texture px per m

    def render(x, y):
        # camera at (x, y, h) looking down; floor texture centred at world origin
        K = cam.camera_matrix()
        Rcw = R_cb                                           # world = body (level, yaw 0)
        Hm = K @ np.c_[Rcw[:, 0], Rcw[:, 1], -Rcw @ np.array([x, y, h])]
        T = np.array([[1 / scale, 0, -400 / scale], [0, 1 / scale, -300 / scale], [0, 0, 1]])
        return cv2.warpPerspective(tex, Hm @ T, (640, 480))

    vo = VisualOdometry(camera=cam, R_cb=R_cb, p_bc=np.zeros(3), image_delay=0.0, seed=4)
    vo.initialise_at_rest(0.0, [0, 0, 9.81], [0, 0, 0], h)
    vo.ekf.P[6:9, 6:9] = np.eye(3) * 0.05 ** 2
    vx = 0.1                                                 # [m/s] true, IMU knows nothing
    t = 0.0
    for k in range(15):
        samples = []
        for _ in range(40):
            t += 0.0025
            samples.append((t, np.array([0, 0, 9.81]), np.zeros(3), h))
        vo.step(render(vx * t, 0.0), t, samples)
    assert abs(vo.ekf.s.v[0] - vx) < 0.03, vo.ekf.s.v
    assert abs(vo.ekf.s.p[0] - vx * t) < 0.06, (vo.ekf.s.p, vx * t)


# ---- features on bare floor (texture above the sensor noise) ---------------------
from companion.tracking import noise_sigma, texture_strength  # noqa: E402


def _stripes(h, w):
    """Bare board: faint grain (+-4.5 DN about 128) that varies across rows only."""
    rows = np.arange(h)[:, None].astype(float)
    g = 3.0 * np.sin(2 * np.pi * rows / 9.0) + 1.5 * np.sin(2 * np.pi * rows / 23.0 + 1.0)
    return 128.0 + np.broadcast_to(g, (h, w))


def _with_noise(img, rng, sigma_n):
    """Fresh white sensor noise sigma_n [DN], rounded to uint8."""
    return np.clip(np.asarray(img, float) + sigma_n * rng.standard_normal(img.shape), 0, 255).astype(np.uint8)


def test_noise_sigma_recovers_white_noise_on_smooth_scene():
    # Immerkaer's estimator is blind to planes: a ramp plus white noise of known sigma
    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[0:480, 0:640]
    for s in (1.0, 3.0, 6.0):
        img = np.clip(60 + 0.2 * xx + 0.1 * yy + s * rng.standard_normal(xx.shape), 0, 255)
        est = noise_sigma(img.astype(np.float32))
        assert abs(est - s) < 0.05 * s, (s, est)


def test_texture_strength_separates_corners_from_noise_and_stripes():
    rng = np.random.default_rng(5)
    h, w, s = 200, 200, 3.0
    noise = 128 + s * rng.standard_normal((h, w))
    stripes = _with_noise(_stripes(h, w), rng, s).astype(float)
    check = 128 + 20.0 * np.sign(np.sin(np.arange(w)[None, :] * np.pi / 16) *
                                 np.sin(np.arange(h)[:, None] * np.pi / 16)) + s * rng.standard_normal((h, w))
    pts = np.array([[100.0, 100.0], [60.0, 140.0], [140.0, 60.0]])
    # white noise alone: its own part is subtracted -> ~0 (the window mean of 29^2 samples)
    assert np.all(np.abs(texture_strength(noise, pts, 31, s)) < 0.3)
    # one-dimensional grain has no second direction: below the threshold
    assert np.all(texture_strength(stripes, pts, 31, s) < 0.5)
    # a 20-DN checkerboard: two strong directions, far above the noise
    assert np.all(texture_strength(check, pts, 31, s) > 10.0)


def test_bare_grain_motion_along_the_stripes_is_not_reported_as_standing_still():
    """Content moving 4 px/frame along stripes (the aperture problem) on the
    right half, textured blobs on the left.  Without the texture check the
    bare half's tracks report no motion; with it every reported track moves by
    the true 4 px."""
    rng = np.random.default_rng(6)
    h, w = 480, 640
    world = _texture(2)[:h + 80, :].astype(float)           # 560 x 800: blobs ...
    world[:, 360:] = _stripes(world.shape[0], world.shape[1] - 360)   # ... then bare board

    def frame(k):   # the view moves +4 px/frame in x over the world (noise is fresh)
        return _with_noise(world[40:40 + h, 4 * k:4 * k + w], rng, 3.0)

    errs = {}
    for label, kw in (("check", {}), ("no check", {"min_texture": None})):
        tr = FeatureTracker(seed=3, **kw)
        e = []
        for k in range(10):
            res = tr.process(frame(k))
            if k > 0:
                e.extend(list((res.prev - res.cur)[:, 0] - 4.0))   # content moves -4 px in x
        errs[label] = np.abs(np.array(e))
    assert len(errs["check"]) > 50
    assert np.percentile(errs["check"], 95) < 0.5
    # the check is what makes the difference: without it many tracks stand still
    assert np.mean(errs["no check"] > 2.0) > 0.2
