"""OpenCV cable detector: flat-field + CLAHE, Otsu-thresholded Canny, Hough, parallel-edge pairing, RANSAC."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from auvsim.camera.intrinsics import Intrinsics
from auvsim.camera.render import CameraFrame, CameraPose
from auvsim.config import DetectorConfig
from auvsim.perception.projection import pixel_cov_to_seafloor, pixel_to_seafloor
from auvsim.types import CableObservation, Detection, NavEstimate


@dataclass(frozen=True)
class ImageLine:
    """A detected cable in the image: endpoints (2, 2) (u, v) at full resolution, width and confidence."""

    endpoints_px: np.ndarray
    width_px: float
    confidence: float
    contrast: float
    support: float


class OpenCVDetector:
    """Finds a dark straight cable of known diameter; reads only the image and the ESTIMATED pose."""

    def __init__(self, intr: Intrinsics, cfg: DetectorConfig, cable_diameter_m: float, seed: int = 0) -> None:
        self.intr = intr
        self.cfg = cfg
        self.cable_diameter_m = cable_diameter_m
        self.small = intr.scaled(cfg.image_scale) if cfg.image_scale < 1.0 else intr
        self._clahe = cv2.createCLAHE(clipLimit=cfg.clahe_clip, tileGridSize=(8, 8))
        self._rng = np.random.default_rng(seed)
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None  # t_s, point, direction (ENU) of the last track
        self._misses = 0

    def expected_width_px(self, altitude_m: float) -> float:
        """Cable width in processed-image pixels seen from `altitude_m` (pinhole, nadir)."""
        return self.small.fx * self.cable_diameter_m / max(altitude_m, 1e-3)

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
        ends_w = pixel_to_seafloor(line.endpoints_px, pose, self.intr)[:, :2]
        length = float(np.linalg.norm(ends_w[1] - ends_w[0]))
        k = max(2, int(np.ceil(length / self.cfg.observation_spacing_m)) + 1)
        t = np.linspace(0.0, 1.0, k)[:, None]
        uv = line.endpoints_px[0][None, :] * (1 - t) + line.endpoints_px[1][None, :] * t
        pts = pixel_to_seafloor(uv, pose, self.intr)[:, :2]
        cov = pixel_cov_to_seafloor(uv, pose, self.intr, self.cfg.pixel_sigma_px)
        d = pts[-1] - pts[0]
        direction = d / max(float(np.linalg.norm(d)), 1e-9)
        return CableObservation(nav.t_s, pts, cov, np.asarray(nav.position_cov_m2, float), line.confidence, direction)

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


def _sample(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    h, w = img.shape
    u = np.clip(np.round(uv[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(uv[:, 1]).astype(int), 0, h - 1)
    return img[v, u].astype(float)
