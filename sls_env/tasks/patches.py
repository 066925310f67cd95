"""An uneven bed: a smooth random field of absorptance across the powder's surface.

Fresh and recycled PA12 are blended in SLS, recycled powder yellows and absorbs more,
and the recoater leaves denser and looser streaks: the share of the beam a particle
takes up varies from place to place by tens of percent. The field here is a
log-normal multiplier of each particle's absorbed share,

    m(x) = exp(σ · g(x) − σ² / 2),    g(x) = √(2 / M) · Σ_j cos(k_j · x + φ_j),

a sum of M random plane waves (directions uniform, wavelengths uniform in
``PATCH_WAVELENGTH_M``, phases uniform), so that g has zero mean and unit variance and
m has mean 1: ``σ`` (``absorption_patchiness``) sets how uneven the bed is without
changing its mean uptake. The wavelengths span one to four beam diameters, so that a
scan meets several patches, each wider than the beam. The amplitude is a modelling
choice, not a measured figure; its presets are in :mod:`.randomization`.
"""

import numpy as np

PATCH_WAVES = 12
"""Plane waves summed into one field (enough for g to be close to Gaussian)."""

PATCH_WAVELENGTH_M = (0.2e-3, 0.8e-3)
"""Range of the waves' wavelengths, m."""


def absorption_field(xy_m, patchiness, rng, out):
    """Into ``out`` ``(N,)``: one episode's multipliers at the particles' (x, y), drawn
    from ``rng`` (nothing is drawn for a patchiness of 0: the field is then all ones)."""
    if patchiness == 0.0:
        out[...] = 1.0
        return out
    angle = rng.uniform(0.0, 2.0 * np.pi, PATCH_WAVES)
    wavelength = rng.uniform(*PATCH_WAVELENGTH_M, PATCH_WAVES)
    phase = rng.uniform(0.0, 2.0 * np.pi, PATCH_WAVES)
    wave = 2.0 * np.pi / wavelength
    k = np.stack([wave * np.cos(angle), wave * np.sin(angle)], axis=1)
    g = np.sqrt(2.0 / PATCH_WAVES) * np.cos(xy_m @ k.T + phase).sum(axis=1)
    np.exp(patchiness * g - 0.5 * patchiness**2, out=out)
    return out
