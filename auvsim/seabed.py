"""Procedural seabed height: gentle relief plus sediment ripples, a pure function of (x, y) and a seed.

MuJoCo z convention: z = 0 is the route's nominal seabed level and z is up (ENU). A route at
775 m depth has its seabed at z ~ 0; the depth of a point is `route.depth_m - z`. Keeping the
numbers small keeps float32 rendering precise; the depth sensor adds the route depth back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Seabed:
    """Seeded seabed height field z(x, y) in metres (ENU, z=0 nominal seabed)."""

    seed: int = 0
    relief_amplitude_m: float = 0.4
    relief_wavelengths_m: tuple[float, ...] = (90.0, 55.0, 33.0, 21.0)
    ripple_amplitude_m: float = 0.015
    ripple_wavelength_m: float = 0.6
    _waves: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng([self.seed, 0x5EABED])
        n = len(self.relief_wavelengths_m)
        ang = rng.uniform(0, np.pi, n)
        phase = rng.uniform(0, 2 * np.pi, n)
        # Longer wavelengths carry more height (red spectrum), normalised to the amplitude.
        amp = np.asarray(self.relief_wavelengths_m) / max(self.relief_wavelengths_m)
        amp = amp / np.sqrt(np.sum(amp**2)) * self.relief_amplitude_m
        k = 2 * np.pi / np.asarray(self.relief_wavelengths_m)
        ripple_dir = rng.uniform(0, np.pi)
        ripple_phase = rng.uniform(0, 2 * np.pi)
        waves = np.column_stack([k * np.cos(ang), k * np.sin(ang), phase, amp])
        ripple = np.array(
            [
                2 * np.pi / self.ripple_wavelength_m * np.cos(ripple_dir),
                2 * np.pi / self.ripple_wavelength_m * np.sin(ripple_dir),
                ripple_phase,
                self.ripple_amplitude_m,
            ]
        )
        object.__setattr__(self, "_waves", np.vstack([waves, ripple]))

    def relief_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Large-scale relief only (what a coarse terrain mesh carries)."""
        return self._sum(np.asarray(x, float), np.asarray(y, float), self._waves[:-1])

    def ripples_m(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Small sediment ripples only (centimetres, sub-metre wavelength)."""
        return self._sum(np.asarray(x, float), np.asarray(y, float), self._waves[-1:])

    def height_m(self, x: np.ndarray, y: np.ndarray, ripples: bool = True) -> np.ndarray:
        """Seabed z at (x, y); with `ripples=False` only the relief."""
        waves = self._waves if ripples else self._waves[:-1]
        return self._sum(np.asarray(x, float), np.asarray(y, float), waves)

    @staticmethod
    def _sum(x: np.ndarray, y: np.ndarray, waves: np.ndarray) -> np.ndarray:
        z = np.zeros(np.broadcast(x, y).shape)
        for kx, ky, ph, a in waves:
            z = z + a * np.sin(kx * x + ky * y + ph)
        return z
