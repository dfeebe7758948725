"""OpenCV cable detectors: Hessian ridge + Hough + profile verification (default), and the first edge-pair pipeline."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import cv2
import numpy as np

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.render import CameraFrame, CameraPose
from auvsim.config import DetectorConfig
from auvsim.perception.projection import line_observation
from auvsim.types import CableObservation, Detection, NavEstimate


@dataclass(frozen=True)
class ImageLine:
    """A detected cable in the image: endpoints (2, 2) (u, v) at full resolution, width and confidence."""

    endpoints_px: np.ndarray
    width_px: float
    confidence: float
    contrast: float
    support: float


class _LineDetector:
    """Shared by the OpenCV pipelines: image line -> seabed observation through the ESTIMATED pose, gating."""

    def __init__(self, intr: Intrinsics, cfg: DetectorConfig, cable_diameter_m: float, seed: int = 0) -> None:
        self.intr = intr
        self.cfg = cfg
        self.cable_diameter_m = cable_diameter_m
        self.small = intr.scaled(cfg.image_scale) if cfg.image_scale < 1.0 else intr
        self._rng = np.random.default_rng(seed)
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # t_s, point, direction (ENU) of the last track
        self._misses = 0

    def expected_width_px(self, altitude_m: float) -> float:
        """Cable width in processed-image pixels seen from `altitude_m` (pinhole, nadir)."""
        return self.small.fx * self.cable_diameter_m / max(altitude_m, 1e-3)

    def detect_line(self, rgb: np.ndarray, altitude_m: float) -> ImageLine | None:
        raise NotImplementedError

    def detect(self, frame: CameraFrame, est_pose: CameraPose, nav: NavEstimate) -> Detection | None:
        """Detection from the image and the ESTIMATED pose only (never `frame.true_pose` or segmentation)."""
        if frame.rgb is None:
            raise ValueError("the opencv detector needs a rendered frame (frame.rgb is None)")
        line = self.detect_line(frame.rgb, est_pose.altitude_m)
        if line is None or line.confidence < self.cfg.min_confidence:
            self._misses += 1
            return None
        obs = self._observation(line, est_pose, nav)
        if self.cfg.temporal_gating and not self._gate(obs):
            self._misses += 1
            return None
        self._misses = 0
        self._last = (nav.t_s, obs.points_enu_m.mean(axis=0), obs.direction_enu)
        info = {"kind": "opencv", "width_px": line.width_px, "contrast": line.contrast, "support": line.support}
        return Detection(obs, line.endpoints_px, line.confidence, info)

    def _observation(self, line: ImageLine, pose: CameraPose, nav: NavEstimate) -> CableObservation:
        obs = line_observation(
            line.endpoints_px, pose, self.intr, self.cfg.pixel_sigma_px, self.cfg.observation_spacing_m, line.confidence
        )
        return dataclasses.replace(obs, t_s=nav.t_s, nav_cov_m2=np.asarray(nav.position_cov_m2, float))

    def _gate(self, obs: CableObservation) -> bool:
        """Accept a line consistent with the recent track (heading and lateral position), or any without one."""
        if self._last is None or self._misses >= self.cfg.gate_frames:
            return True
        _, p_last, d_last = self._last
        d = obs.direction_enu
        cosang = abs(float(np.dot(d, d_last)))
        if cosang < math.cos(math.radians(self.cfg.gate_angle_deg)):
            return False
        n_last = np.array([-d_last[1], d_last[0]])
        return abs(float(np.dot(obs.points_enu_m.mean(axis=0) - p_last, n_last))) <= self.cfg.gate_lateral_m


class EdgePairDetector(_LineDetector):
    """The first pipeline (kept as the benchmark baseline): a DARK cable as two parallel Canny edges.

    Flat-field + CLAHE, Otsu-thresholded Canny, Hough, parallel-edge pairing, RANSAC refit.
    """

    def __init__(self, intr: Intrinsics, cfg: DetectorConfig, cable_diameter_m: float, seed: int = 0) -> None:
        super().__init__(intr, cfg, cable_diameter_m, seed)
        self._clahe = cv2.createCLAHE(clipLimit=cfg.clahe_clip, tileGridSize=(8, 8))

    def preprocess(self, rgb: np.ndarray) -> np.ndarray:
        """Grey, resampled, flat-fielded (lamp falloff and vignetting divided out) and CLAHE-equalised."""
        s = self.small
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        if (gray.shape[1], gray.shape[0]) != (s.width, s.height):
            gray = cv2.resize(gray, (s.width, s.height), interpolation=cv2.INTER_AREA)
        bg = cv2.resize(gray, (max(2, s.width // 16), max(2, s.height // 16)), interpolation=cv2.INTER_AREA)
        bg = cv2.resize(bg, (s.width, s.height), interpolation=cv2.INTER_LINEAR)
        flat = cv2.divide(gray, np.maximum(bg, 1), scale=128)
        return self._clahe.apply(flat)

    def detect_line(self, rgb: np.ndarray, altitude_m: float) -> ImageLine | None:
        """The best cable line in the image, or None."""
        cfg = self.cfg
        img = cv2.GaussianBlur(self.preprocess(rgb), (5, 5), 1.0)
        h, w = img.shape
        # Otsu-Canny: the Otsu threshold of the equalised image is the high hysteresis threshold (and half
        # of it the low one); the sediment texture CLAHE amplifies stays below it, the cable's edges do not.
        otsu, _ = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        high = max(float(otsu), cfg.canny_min_high)
        edges = cv2.Canny(img, 0.5 * high, high)
        min_len = cfg.min_line_frac * min(h, w)
        segs = cv2.HoughLinesP(edges, 1, np.pi / 180, cfg.hough_votes, minLineLength=min_len, maxLineGap=6)
        if segs is None or len(segs) < 2:
            return None
        segs = np.asarray(segs).reshape(-1, 4).astype(float)
        width = self.expected_width_px(altitude_m)
        best = self._best_pair(segs, img, width)
        if best is None:
            return None
        point, direction, sep, contrast = best
        refined = self._ransac(edges, point, direction, sep)
        if refined is None:
            return None
        point, direction, lo, hi, support = refined
        conf = 0.5 * min(1.0, support / 0.6) + 0.5 * min(1.0, contrast / (3.0 * max(cfg.min_contrast, 1e-6)))
        ends = np.array([point + lo * direction, point + hi * direction])
        sc = self.small.width / self.intr.width
        ends_full = (ends + 0.5) / sc - 0.5
        return ImageLine(ends_full, sep / sc, conf, contrast, support)

    def _best_pair(self, segs: np.ndarray, img: np.ndarray, width: float) -> tuple | None:
        cfg = self.cfg
        segs = segs[np.argsort(-np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]))[:60]]
        p0, p1 = segs[:, :2], segs[:, 2:]
        d = p1 - p0
        length = np.linalg.norm(d, axis=1)
        u = d / length[:, None]
        nrm = np.column_stack([-u[:, 1], u[:, 0]])
        ang = np.arctan2(u[:, 1], u[:, 0]) % np.pi
        dang = np.abs(ang[:, None] - ang[None, :])
        dang = np.minimum(dang, np.pi - dang)
        mid = 0.5 * (p0 + p1)
        sep = np.abs(np.einsum("ijk,ik->ij", mid[None, :, :] - p0[:, None, :], nrm))
        a = np.einsum("ijk,ik->ij", p0[None, :, :] - p0[:, None, :], u)
        b = np.einsum("ijk,ik->ij", p1[None, :, :] - p0[:, None, :], u)
        lo_ab, hi_ab = np.minimum(a, b), np.maximum(a, b)
        overlap = np.minimum(hi_ab, length[:, None]) - np.maximum(lo_ab, 0.0)
        tol = cfg.width_tolerance
        ok = (
            (dang < math.radians(cfg.max_pair_angle_deg))
            & (sep >= max(1.0, (1 - tol) * width))
            & (sep <= (1 + tol) * width + 1.0)
            & (overlap > 0.3 * np.minimum(length[:, None], length[None, :]))
        )
        ok &= np.triu(np.ones_like(ok), 1).astype(bool)
        cand = np.argwhere(ok)
        if len(cand) == 0:
            return None
        best, best_score = None, 0.0
        for i, j in cand[np.argsort(-overlap[ok])][:20]:
            # Centre line of the pair: i's line moved half way towards j's.
            side = float(np.sign(np.dot(mid[j] - p0[i], nrm[i])))
            s_ij = float(sep[i, j])
            c0 = p0[i] + nrm[i] * side * 0.5 * s_ij
            t0, t1 = max(0.0, lo_ab[i, j]), min(length[i], hi_ab[i, j])
            ts = np.linspace(t0, t1, 16)
            centre = c0[None, :] + ts[:, None] * u[i][None, :]
            off = nrm[i] * max(1.5 * s_ij, 3.0)
            inside = _sample(img, centre)
            outside = 0.5 * (_sample(img, centre + off) + _sample(img, centre - off))
            contrast = float(np.median(outside - inside))
            if contrast < cfg.min_contrast:
                continue
            score = contrast * float(overlap[i, j])
            if score > best_score:
                best, best_score = (c0, u[i], s_ij, contrast), score
        return best

    def _ransac(self, edges: np.ndarray, point: np.ndarray, direction: np.ndarray, sep: float) -> tuple | None:
        """Refit the centre line to the edge pixels of both cable edges; (point, dir, lo, hi, support)."""
        vs, us = np.nonzero(edges)
        pts = np.column_stack([us, vs]).astype(float)
        nrm = np.array([-direction[1], direction[0]])
        off = (pts - point) @ nrm
        near = np.abs(off) < 0.5 * sep + 2.0
        pts, off = pts[near], off[near]
        if len(pts) < 10:
            return None
        # Move each edge onto the centre line by its side's median offset, then fit one line.
        centred = pts.copy()
        for side in (off >= 0, off < 0):
            if side.any():
                centred[side] -= np.median(off[side]) * nrm
        best_inl = None
        n = len(centred)
        for _ in range(48):
            i, j = self._rng.integers(0, n, 2)
            d = centred[j] - centred[i]
            dn = np.hypot(*d)
            if dn < 5.0:
                continue
            nn = np.array([-d[1], d[0]]) / dn
            inl = np.abs((centred - centred[i]) @ nn) < 1.0
            if best_inl is None or inl.sum() > best_inl.sum():
                best_inl = inl
        if best_inl is None or best_inl.sum() < 10:
            return None
        q = centred[best_inl]
        c = q.mean(axis=0)
        _, _, vt = np.linalg.svd(q - c, full_matrices=False)
        dirn = vt[0] if np.dot(vt[0], direction) >= 0 else -vt[0]
        along = (q - c) @ dirn
        lo, hi = float(along.min()), float(along.max())
        # Support: share of the line's length with edge pixels on it (two edges, one pixel each per step).
        bins = np.unique(np.round(along).astype(int))
        support = len(bins) / max(hi - lo + 1.0, 1.0)
        return c, dirn, lo, hi, support


class OpenCVDetector(_LineDetector):
    """A straight cable of known diameter, dark or bright, as a ridge in the Hessian at the cable's scale.

    Classical OpenCV only (no learning): flat-field, scale-normalised Hessian ridge strength at the width the
    ESTIMATED altitude predicts (both polarities, so yellow jackets count as much as black ones), robust
    threshold, probabilistic Hough for candidate lines, then each candidate is verified along its length
    with across-line profiles: the band must be darker (brighter) than BOTH sides (a step edge such as a
    trawl scar's rim fails), hold that contrast over most of its length, and have the expected width (ropes
    and chains are thinner, scars and pipes wider). The line is refitted to the sub-pixel profile centres.
    """

    _OFFSETS = np.linspace(-3.0, 3.0, 25)  # across-line profile offsets in expected widths

    # Below this expected width (processing pixels) the cable is processed at full resolution instead:
    # the Hessian needs ~3 px across a bar to resolve it (sigma >= 0.8 px).
    MIN_WIDTH_PX = 2.0
    # The oriented bank runs at a whole-factor coarser scale where the cable is at least this wide.
    BANK_WIDTH_PX = 2.3

    def processing_intrinsics(self, altitude_m: float) -> Intrinsics:
        """`image_scale` intrinsics, or full resolution when the cable would be thinner than MIN_WIDTH_PX."""
        if self.expected_width_px(altitude_m) < self.MIN_WIDTH_PX:
            return self.intr
        return self.small

    def preprocess(self, rgb: np.ndarray, s: Intrinsics | None = None) -> np.ndarray:
        """Grey at processing resolution, divided by its smooth background (1.0 = local seabed brightness)."""
        s = s or self.small
        gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
        if (gray.shape[1], gray.shape[0]) != (s.width, s.height):
            gray = cv2.resize(gray, (s.width, s.height), interpolation=cv2.INTER_AREA)
        g = gray.astype(np.float32)
        bg = cv2.resize(g, (max(2, s.width // 16), max(2, s.height // 16)), interpolation=cv2.INTER_AREA)
        bg = cv2.resize(bg, (s.width, s.height), interpolation=cv2.INTER_LINEAR)
        return g / np.maximum(bg, np.float32(2.0))

    def ridge_strength(self, flat: np.ndarray, width_px: float) -> tuple[np.ndarray, np.ndarray]:
        """(dark, bright) signed, scale-normalised ridge strength at the cable's scale (see `ridge_maps`)."""
        (dark, _), (bright, _) = self.ridge_maps(flat, width_px)
        return dark, bright

    def ridge_maps(self, flat: np.ndarray, width_px: float) -> tuple[tuple[np.ndarray, np.ndarray | None], ...]:
        """((dark, direction), (bright, direction)): ridge strength and the index of its best direction.

        The direction index (uint8, line direction pi k / `ridge_orientations`) is None for the Hessian.

        Across the line: the second derivative of a Gaussian at sigma = w / (2 sqrt 3), which matches a bar of
        width w best (Lindeberg 1998, "Edge and ridge detection with automatic scale selection", IJCV 30(2));
        never below 0.8 px, where pixel noise dominates. With `ridge_along_widths` > 0 the filter is also a
        Gaussian of that many widths ALONG the line, in `ridge_orientations` directions (an oriented filter
        bank, Freeman & Adelson 1991 "The design and use of steerable filters", IEEE PAMI 13(9)): sediment
        grain at the cable's own scale (cm grain is ~2 px here, the cable ~5) has no common direction over
        that length and averages out, a straight cable adds up. Without it: the isotropic Hessian.
        """
        sigma = max(0.8, width_px / (2.0 * math.sqrt(3.0)))
        if self.cfg.ridge_along_widths > 0.0:
            # The bank runs where the cable is ~2.3 px wide (sigma 0.67-1.3 px): the image is area-averaged by a
            # whole factor first (which also averages away mm grain) and the answer interpolated back.
            f = max(1, int(width_px // self.BANK_WIDTH_PX))
            if f == 1:
                return self._oriented_ridges(flat, sigma, self.cfg.ridge_along_widths * max(width_px, 1.5))
            h, w = flat.shape
            small = cv2.resize(flat, (max(2, w // f), max(2, h // f)), interpolation=cv2.INTER_AREA)
            wf = width_px * small.shape[1] / w
            sig_f = max(0.6, wf / (2.0 * math.sqrt(3.0)))
            maps = self._oriented_ridges(small, sig_f, self.cfg.ridge_along_widths * wf)
            return tuple(
                (
                    cv2.resize(r, (w, h), interpolation=cv2.INTER_LINEAR),
                    cv2.resize(k, (w, h), interpolation=cv2.INTER_NEAREST),
                )
                for r, k in maps
            )
        sm = cv2.GaussianBlur(flat, (0, 0), sigma)
        dxx = cv2.Sobel(sm, cv2.CV_32F, 2, 0, ksize=3)
        dyy = cv2.Sobel(sm, cv2.CV_32F, 0, 2, ksize=3)
        dxy = cv2.Sobel(sm, cv2.CV_32F, 1, 1, ksize=3)
        half_tr = 0.5 * (dxx + dyy)
        root = cv2.sqrt(0.25 * (dxx - dyy) ** 2 + dxy * dxy)
        s2 = np.float32(sigma * sigma)
        l1, l2 = half_tr + root, half_tr - root  # l1 >= l2
        # Across a dark line the curvature is strongly positive and along it ~0 (opposite for a bright
        # line); subtracting the other eigenvalue's size suppresses blobs such as pebbles.
        dark = l1 - np.abs(l2)
        bright = -l2 - np.abs(l1)
        return (dark * s2, None), (bright * s2, None)

    def _oriented_ridges(self, flat: np.ndarray, sigma_px: float, along_px: float) -> tuple[tuple, tuple]:
        """Oriented bank: per pixel the best direction's across-curvature less the size of the orthogonal one's.

        The across-curvature is steered from the Hessian at `sigma_px` (exact for a Gaussian's second
        derivatives); the along-line support is a 1-D box of the same sigma in a frame rotated so the direction
        is the x axis (two affine warps per direction, far cheaper than 2-D kernels as long as the support).
        """
        n = self.cfg.ridge_orientations
        sm = cv2.GaussianBlur(flat, (0, 0), sigma_px)
        s2 = np.float32(sigma_px * sigma_px)
        dxx = cv2.Sobel(sm, cv2.CV_32F, 2, 0, ksize=3) * s2
        dyy = cv2.Sobel(sm, cv2.CV_32F, 0, 2, ksize=3) * s2
        dxy = cv2.Sobel(sm, cv2.CV_32F, 1, 1, ksize=3) * s2
        h, w = flat.shape
        # A box of the same sigma (length sqrt(12) sigma): running sums, so its cost does not grow with length.
        box = max(3, int(round(math.sqrt(12.0) * along_px)) | 1)
        resp = []
        for k in range(n):
            th = math.pi * k / n
            c, s = math.cos(th), math.sin(th)
            # Second derivative across a line of direction (c, s), i.e. along its normal (-s, c).
            r = cv2.scaleAdd(dxy, -2.0 * s * c, cv2.addWeighted(dxx, s * s, dyy, c * c, 0.0))
            if k == 0 or 2 * k == n:  # along an image axis: no warp needed
                resp.append(cv2.blur(r, (box, 1) if k == 0 else (1, box), borderType=cv2.BORDER_REPLICATE))
                continue
            # The rotated image's own bounding box: nothing is lost at the corners, nothing more is warped.
            cw, ch = int(math.ceil(w * abs(c) + h * abs(s))) + 2, int(math.ceil(w * abs(s) + h * abs(c))) + 2
            m = cv2.getRotationMatrix2D((0.5 * (w - 1), 0.5 * (h - 1)), math.degrees(th), 1.0)
            m[:, 2] += (0.5 * (cw - w), 0.5 * (ch - h))
            rot = cv2.warpAffine(r, m, (cw, ch), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
            rot = cv2.blur(rot, (box, 1), borderType=cv2.BORDER_REPLICATE)
            resp.append(cv2.warpAffine(rot, m, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP))
        # A line answers in its own direction only; a pebble or a grain blob about equally in all, so
        # subtracting the size of the orthogonal direction's answer suppresses it (as l1 - |l2| does for the
        # Hessian). Running maxima: argmax over a stacked bank is several times slower.
        dark = np.full((h, w), -np.inf, np.float32)
        bright = np.full((h, w), -np.inf, np.float32)
        kd, kb = np.zeros((h, w), np.uint8), np.zeros((h, w), np.uint8)
        for k in range(n):
            r, perp = resp[k], cv2.absdiff(resp[(k + n // 2) % n], 0.0)
            for best, idx, cand in ((dark, kd, cv2.subtract(r, perp)), (bright, kb, cv2.subtract(-r, perp))):
                better = cv2.compare(cand, best, cv2.CMP_GT)
                cv2.copyTo(cand, better, best)
                idx[better > 0] = k
        return (dark, kd), (bright, kb)

    def detect_line(self, rgb: np.ndarray, altitude_m: float) -> ImageLine | None:
        """The best verified cable line in the image, or None."""
        cfg = self.cfg
        s = self.processing_intrinsics(altitude_m)
        flat = self.preprocess(rgb, s)
        h, w = flat.shape
        width = max(s.fx * self.cable_diameter_m / max(altitude_m, 1e-3), 1.0)
        fine = cv2.GaussianBlur(flat, (0, 0), 0.7)
        best = None
        min_len = cfg.min_line_frac * min(h, w)
        for polarity, (resp, dirs) in zip((1.0, -1.0), self.ridge_maps(flat, width), strict=True):
            # Robust level and spread of the response from a sparse sample (the cable covers few pixels).
            sample = resp[::3, ::3]
            med = float(np.median(sample))
            mad = float(np.median(np.abs(sample - med))) * 1.4826
            above = resp > med + cfg.ridge_k_mad * max(mad, 1e-6)
            if dirs is not None:
                # The bank's answer is as wide as the cable blurred: keep its crest only (non-maximum
                # suppression across the best direction, as Canny does), or Hough fits the band's diagonal.
                above &= _crest(resp, dirs, cfg.ridge_orientations)
            mask = above.astype(np.uint8)
            segs = cv2.HoughLinesP(
                mask, 1, np.pi / 180, cfg.hough_votes, minLineLength=min_len, maxLineGap=int(2 * width) + 3
            )
            if segs is None:
                continue
            for seg in _distinct_lines(np.asarray(segs).reshape(-1, 4).astype(float), 2.0 * width + 2.0)[
                : cfg.ridge_candidates
            ]:
                cand = self._verify(fine, seg, width, polarity)
                if cand is not None and (best is None or cand[-1] > best[-1]):
                    best = cand
        if best is None:
            return None
        ends, width_meas, contrast, support, _score = best
        conf = 0.5 * min(1.0, support / 0.8) + 0.5 * min(1.0, contrast / (3.0 * cfg.ridge_min_contrast))
        sc = s.width / self.intr.width
        return ImageLine((ends + 0.5) / sc - 0.5, width_meas / sc, conf, contrast, support)

    def _profiles(self, img: np.ndarray, p0: np.ndarray, u: np.ndarray, ts: np.ndarray, width: float) -> np.ndarray:
        """(len(ts), len(_OFFSETS)) bilinear samples across the line at along-line positions `ts`.

        With `ridge_along_widths` > 0 each profile is the mean of a strip of that many widths either side
        along the line, so grain finer than the strip does not decide a profile's contrast on its own.
        """
        nrm = np.array([-u[1], u[0]])
        off = self._OFFSETS * max(width, 1.5)
        half = self.cfg.ridge_along_widths * max(width, 1.5)
        along = np.linspace(-half, half, 7) if half > 0 else np.zeros(1)
        t = ts[:, None, None] + along[None, None, :]
        pts = p0 + t[..., None] * u + (off[None, :, None, None] * nrm)
        mx, my = pts[..., 0].astype(np.float32), pts[..., 1].astype(np.float32)
        shape = mx.shape
        out = cv2.remap(
            img, mx.reshape(shape[0], -1), my.reshape(shape[0], -1), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return out.reshape(shape).mean(axis=2)

    def _verify(self, img: np.ndarray, seg: np.ndarray, width: float, polarity: float) -> tuple | None:
        """Check a Hough segment with across-line profiles; (ends, width, contrast, support, score) or None."""
        cfg = self.cfg
        h, w = img.shape
        p0, p1 = seg[:2], seg[2:]
        u = (p1 - p0) / max(float(np.linalg.norm(p1 - p0)), 1e-9)
        for _refit in range(2):
            # The whole line across the image: the cable usually runs through it, and a burial ends it early.
            t_lo, t_hi = _clip_line(p0, u, w, h)
            if t_hi - t_lo < cfg.min_line_frac * min(h, w):
                return None
            ts = np.arange(t_lo + 1.0, t_hi - 1.0, max(2.0, width))
            prof = polarity * self._profiles(img, p0, u, ts, width)
            off = self._OFFSETS
            band = np.abs(off) <= 0.5
            left = prof[:, (off >= -2.5) & (off <= -1.25)].mean(axis=1)
            right = prof[:, (off >= 1.25) & (off <= 2.5)].mean(axis=1)
            side = np.minimum(left, right)
            # The band darker (brighter) than BOTH sides: a step edge has one side only. The band's mean, not
            # its extreme, so a cable seen as two dark rims (lamp shading of a pale jacket) counts whole.
            contrast = side - prof[:, band].mean(axis=1)
            # Seabed of one kind on both sides: the rim of a lit sediment mound or berm is a dark band between
            # a bright and a dull side, a cable on the seabed has (nearly) the same brightness either side.
            asym = np.abs(left - right)
            good = (contrast > cfg.ridge_min_contrast) & (asym <= cfg.ridge_max_asymmetry * contrast)
            run = _longest_run(good, max_gap=2)
            if run is None:
                return None
            a, b = run
            if ts[b] - ts[a] < cfg.min_line_frac * min(h, w):
                return None
            if float(good[a : b + 1].mean()) < cfg.ridge_min_support:
                return None
            sel = np.arange(a, b + 1)
            sel = sel[good[sel]]
            if len(sel) < 4:
                return None
            # Centre of each supporting profile: centroid of its dip around the line.
            win = np.abs(off) <= 0.85
            wts = np.clip(side[sel, None] - prof[sel][:, win], 0.0, None)
            centre_off = (wts @ off[win]) / np.maximum(wts.sum(axis=1), 1e-9) * max(width, 1.5)
            nrm = np.array([-u[1], u[0]])
            pts = p0[None, :] + ts[sel, None] * u[None, :] + centre_off[:, None] * nrm[None, :]
            vx, vy, cx, cy = cv2.fitLine(pts.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
            u_new = np.array([vx, vy], float)
            if np.dot(u_new, u) < 0:
                u_new = -u_new
            p0, u = np.array([cx, cy], float), u_new
            along = (pts - p0) @ u
            ends = np.array([p0 + along.min() * u, p0 + along.max() * u])
        support = float(good[a : b + 1].mean())
        # Width: extent of the mean profile's dip deeper than half the band's mean depth.
        mean = prof[sel].mean(axis=0)
        side_m = float(
            np.minimum(mean[(off >= -2.5) & (off <= -1.25)].mean(), mean[(off >= 1.25) & (off <= 2.5)].mean())
        )
        depth = side_m - float(mean[band].mean())
        near = np.flatnonzero((np.abs(off) <= 1.5) & (mean < side_m - 0.5 * depth))
        width_meas = (near[-1] - near[0] + 1) * (off[1] - off[0]) * max(width, 1.5) if len(near) else 0.0
        # Expected: the bar blurred by the smoothing and the optics (~0.8 px sigma at processing scale).
        expected = math.sqrt(width**2 + (2.355 * 0.8) ** 2)
        tol = cfg.width_tolerance
        if not (expected / (1 + tol) <= width_meas <= expected * (1 + tol)):
            return None
        c_med = float(np.median(contrast[sel]))
        score = c_med * support * float(ts[b] - ts[a])
        return ends, width_meas, c_med, support, score


def _crest(resp: np.ndarray, dirs: np.ndarray, n: int) -> np.ndarray:
    """Pixels no lower than both 8-neighbours across their best line direction (pi k / n for dirs == k)."""
    h, w = resp.shape
    pad = np.pad(resp, 1, mode="edge")
    keep = np.zeros((h, w), bool)
    for k in range(n):
        th = math.pi * k / n
        dx, dy = int(round(-math.sin(th))), int(round(math.cos(th)))
        a = pad[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
        b = pad[1 - dy : 1 - dy + h, 1 - dx : 1 - dx + w]
        keep |= (dirs == k) & (resp >= a) & (resp >= b)
    return keep


def _distinct_lines(segs: np.ndarray, sep_px: float, angle_deg: float = 4.0) -> list[np.ndarray]:
    """Hough segments longest first, dropping any on (nearly) the same line as a longer one kept."""
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    kept: list[np.ndarray] = []
    dirs: list[np.ndarray] = []
    cos_tol = math.cos(math.radians(angle_deg))
    for k in np.argsort(-lengths):
        seg = segs[k]
        d = (seg[2:] - seg[:2]) / max(lengths[k], 1e-9)
        mid = 0.5 * (seg[:2] + seg[2:])
        dup = False
        for s_kept, d_kept in zip(kept, dirs, strict=True):
            if (
                abs(float(d @ d_kept)) >= cos_tol
                and abs(float((mid - s_kept[:2]) @ np.array([-d_kept[1], d_kept[0]]))) < sep_px
            ):
                dup = True
                break
        if not dup:
            kept.append(seg)
            dirs.append(d)
    return kept


def _clip_line(p0: np.ndarray, u: np.ndarray, w: int, h: int) -> tuple[float, float]:
    """Parameter range [t_lo, t_hi] of p0 + t u inside the image (Liang-Barsky)."""
    t_lo, t_hi = -1e9, 1e9
    for k, size in ((0, w), (1, h)):
        if abs(u[k]) < 1e-12:
            if not 0 <= p0[k] <= size - 1:
                return 0.0, -1.0
            continue
        a, b = (0 - p0[k]) / u[k], (size - 1 - p0[k]) / u[k]
        t_lo, t_hi = max(t_lo, min(a, b)), min(t_hi, max(a, b))
    return t_lo, t_hi


def _longest_run(good: np.ndarray, max_gap: int) -> tuple[int, int] | None:
    """(first, last) index of the longest run of True, bridging gaps of up to `max_gap` False."""
    idx = np.flatnonzero(good)
    if len(idx) == 0:
        return None
    breaks = np.flatnonzero(np.diff(idx) > max_gap + 1)
    starts = np.concatenate([[0], breaks + 1])
    stops = np.concatenate([breaks, [len(idx) - 1]])
    k = int(np.argmax(idx[stops] - idx[starts]))
    return int(idx[starts[k]]), int(idx[stops[k]])


def _run_width(below: np.ndarray, centre: int) -> float:
    """Length of the run of True through `centre` (in samples)."""
    if not below[centre]:
        return 0.0
    lo = centre
    while lo > 0 and below[lo - 1]:
        lo -= 1
    hi = centre
    while hi < len(below) - 1 and below[hi + 1]:
        hi += 1
    return float(hi - lo + 1)


def _sample(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    h, w = img.shape
    u = np.clip(np.round(uv[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(uv[:, 1]).astype(int), 0, h - 1)
    return img[v, u].astype(float)
