"""Shi-Tomasi corners + pyramidal Lucas-Kanade with the report's economy (§3.2, §5.2.1).

Per image: track the kept features of the previous image into this one (LK,
window 31 px, 3 pyramid levels, bounded iterations); then prepare the set to
track into the next image: drop tracked features at random (probability
``discard_p`` each, the report's code: 1/17), and if fewer than N_OPTIMAL
remain, detect (N_OPTIMAL - n)/2 new Shi-Tomasi corners in a randomly placed
window whose sides are a quarter of the image's (§5.2.1).  All randomness comes
from the seeded ``numpy.random.Generator`` passed in.

Texture above the sensor noise (ours, docs/companion.md "Features on bare
floor"): Shi-Tomasi's quality level is relative to the best corner of the
detection window, so over bare floor it accepts "corners" made of sensor noise
and faint one-dimensional grain.  LK cannot measure motion there: such tracks
stay near their start (measured on rendered climbs: they report ~45 % of the
true image motion) and, when they are the majority, RANSAC takes their
consensus for the motion.  Every feature kept for tracking must therefore have
texture at LK's own scale: the smaller eigenvalue of the Sobel structure
tensor over the LK window, minus what white noise of the image's measured
sigma contributes (12 sigma^2 per eigenvalue for the 3x3 Sobel pair), at least
``min_texture`` times that noise contribution.

Pixel coordinates: x right, y down [px], as float32 arrays (N, 2).
"""
import cv2
import numpy as np

from . import config

SOBEL_NOISE_GAIN = 12.0        # [-] sum of squared 3x3 Sobel weights: var(gx) = var(gy) = 12 sigma^2
                               #     for white noise of variance sigma^2 (and cov(gx, gy) = 0)


def noise_sigma(img):
    """Sensor-noise standard deviation of a grey image [DN], Immerkaer's
    estimator (1996): the mean absolute response to the 3x3 mask
    [[1,-2,1],[-2,4,-2],[1,-2,1]] (blind to planes and to most smooth image
    structure) times sqrt(pi/2) / 6."""
    m = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], np.float32)
    r = cv2.filter2D(np.asarray(img, np.float32), -1, m)[1:-1, 1:-1]
    return float(np.sqrt(np.pi / 2.0) * np.mean(np.abs(r)) / 6.0)


def texture_strength(img, pts, win, sigma):
    """Per point (N,2) [px]: the smaller eigenvalue of the Sobel structure
    tensor averaged over the win x win window around it, minus the white-noise
    part 12 sigma^2, in units of that noise part (0: noise alone; <0 possible).
    Points whose window leaves the image are clipped to it."""
    pts = np.asarray(pts, float).reshape(-1, 2)
    out = np.full(len(pts), -1.0)
    if len(pts) == 0:
        return out
    h, w = img.shape[:2]
    r = int(win) // 2 + 1
    f = np.asarray(img, np.float32)
    noise = SOBEL_NOISE_GAIN * max(sigma, 1e-3) ** 2
    for k, (x, y) in enumerate(pts):
        xi, yi = int(round(x)), int(round(y))
        x0, x1 = max(0, xi - r), min(w, xi + r + 1)
        y0, y1 = max(0, yi - r), min(h, yi + r + 1)
        if x1 - x0 < 5 or y1 - y0 < 5:
            continue
        patch = f[y0:y1, x0:x1]
        gx = cv2.Sobel(patch, cv2.CV_32F, 1, 0, ksize=3)[1:-1, 1:-1]
        gy = cv2.Sobel(patch, cv2.CV_32F, 0, 1, ksize=3)[1:-1, 1:-1]
        a = float(np.mean(gx * gx))
        b = float(np.mean(gx * gy))
        c = float(np.mean(gy * gy))
        lmin = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)
        out[k] = (lmin - noise) / noise
    return out


class TrackResult:
    """Matched features between the previous and the current image [px] (N, 2)."""
    __slots__ = ("prev", "cur", "n_before", "n_lost")

    def __init__(self, prev, cur, n_before, n_lost):
        self.prev, self.cur, self.n_before, self.n_lost = prev, cur, n_before, n_lost


class FeatureTracker:
    def __init__(self, rng=None, seed=1, n_optimal=config.N_OPTIMAL, discard_p=config.DISCARD_P,
                 discard_fraction=None, roi_fraction=config.ROI_FRACTION, lk_win=config.LK_WIN,
                 lk_levels=config.LK_LEVELS, lk_iters=config.LK_MAX_ITERS, lk_eps=config.LK_EPS,
                 max_err=config.LK_MAX_ERR, min_dist=config.GFTT_MIN_DIST, quality=config.GFTT_QUALITY,
                 mask_rect=config.MASK_CORNER, min_texture=config.MIN_TEXTURE):
        """``discard_fraction`` (e.g. 1/3, the report's text) replaces the
        per-feature probability ``discard_p`` (the report's code) when given.
        ``min_texture``: see the module docstring (None: no texture check)."""
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        self.n_optimal = int(n_optimal)
        self.discard_p = float(discard_p)
        self.discard_fraction = discard_fraction
        self.roi_fraction = float(roi_fraction)
        self.lk_params = dict(winSize=(int(lk_win), int(lk_win)), maxLevel=int(lk_levels) - 1,
                              criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS,
                                        int(lk_iters), float(lk_eps)))
        self.max_err = float(max_err)
        self.min_dist = float(min_dist)
        self.quality = float(quality)
        self.mask_rect = mask_rect
        self.min_texture = None if min_texture is None else float(min_texture)
        self.lk_win = int(lk_win)
        self.n_weak = 0               # features refused for too little texture (counter)
        self.prev_img = None
        self.pts = np.zeros((0, 2), np.float32)   # features in prev_img to be tracked

    def reset(self):
        self.prev_img = None
        self.pts = np.zeros((0, 2), np.float32)

    # ------------------------------------------------------------------
    def _in_image(self, p, shape):
        h, w = shape[:2]
        ok = (p[:, 0] >= 0) & (p[:, 0] <= w - 1) & (p[:, 1] >= 0) & (p[:, 1] <= h - 1)
        if self.mask_rect is not None:
            x0, y0, x1, y1 = self.mask_rect
            ok &= ~((p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= y0) & (p[:, 1] <= y1))
        return ok

    def _discard(self, pts):
        n = len(pts)
        if n == 0:
            return pts
        if self.discard_fraction is not None:
            k = int(round(n * float(self.discard_fraction)))
            keep = np.ones(n, bool)
            if k > 0:
                keep[self.rng.choice(n, k, replace=False)] = False
        else:
            keep = self.rng.random(n) >= self.discard_p
        return pts[keep]

    def _detect(self, img, pts):
        n_new = (self.n_optimal - len(pts)) // 2
        if n_new <= 0:
            return pts
        h, w = img.shape[:2]
        rw, rh = int(w * self.roi_fraction), int(h * self.roi_fraction)
        x0 = int(self.rng.integers(0, w - rw + 1))
        y0 = int(self.rng.integers(0, h - rh + 1))
        mask = np.zeros((h, w), np.uint8)
        mask[y0:y0 + rh, x0:x0 + rw] = 255
        if self.mask_rect is not None:
            a, b, c, d = [int(v) for v in self.mask_rect]
            mask[b:d + 1, a:c + 1] = 0
        for p in pts:  # keep new corners away from tracked ones
            cv2.circle(mask, (int(p[0]), int(p[1])), int(self.min_dist), 0, -1)
        # with the texture check, ask for more candidates and keep the best that pass
        ask = n_new if self.min_texture is None else 3 * n_new
        new = cv2.goodFeaturesToTrack(img, maxCorners=ask, qualityLevel=self.quality,
                                      minDistance=self.min_dist, mask=mask,
                                      blockSize=config.GFTT_BLOCK)
        if new is None:
            return pts
        new = new.reshape(-1, 2).astype(np.float32)
        if self.min_texture is not None:
            ok = texture_strength(img, new, self.lk_win, self._sigma) >= self.min_texture
            self.n_weak += int((~ok).sum())
            new = new[ok][:n_new]
        return np.vstack([pts, new])

    # ------------------------------------------------------------------
    def process(self, img):
        """Track into grey image ``img`` (uint8 HxW); return a TrackResult.

        The first image returns an empty result (nothing to track from)."""
        if img is None or img.ndim != 2 or img.dtype != np.uint8:
            raise ValueError("expected a 2-D uint8 grey image")
        if self.prev_img is not None and self.prev_img.shape != img.shape:
            raise ValueError("image size changed")
        prev_pts = self.pts
        n_before = len(prev_pts)
        if self.prev_img is not None and n_before > 0:
            cur, st, err = cv2.calcOpticalFlowPyrLK(self.prev_img, img,
                                                    prev_pts.reshape(-1, 1, 2), None,
                                                    **self.lk_params)
            cur = cur.reshape(-1, 2)
            ok = (st.reshape(-1) == 1) & (err.reshape(-1) < self.max_err) & self._in_image(cur, img.shape)
            res = TrackResult(prev_pts[ok], cur[ok], n_before, int(n_before - ok.sum()))
            kept = cur[ok]
        else:
            res = TrackResult(np.zeros((0, 2), np.float32), np.zeros((0, 2), np.float32), n_before, 0)
            kept = np.zeros((0, 2), np.float32)
        self._sigma = noise_sigma(img) if self.min_texture is not None else None
        if self.min_texture is not None and len(kept):
            # a tracked feature is tracked on from this image only if it still has texture here
            ok = texture_strength(img, kept, self.lk_win, self._sigma) >= self.min_texture
            self.n_weak += int((~ok).sum())
            kept = kept[ok]
        kept = self._discard(kept)
        kept = self._detect(img, kept)
        self.pts = kept.astype(np.float32)
        self.prev_img = img
        return res
