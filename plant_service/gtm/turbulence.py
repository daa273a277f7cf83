"""Dryden turbulence (MIL-F-8785C forms), body axes, driven by seeded white noise.

    H_u(s) = σ_u √(2L/(πV)) / (1 + τ s)
    H_v(s) = σ_v √(L/(πV)) (1 + √3 τ s) / (1 + τ s)²,   H_w likewise with σ_w,   τ = L/V
With white noise of intensity π (E[n(t) n(t')] = π δ(t − t')) each output has variance σ². Sampled
at the integration step h: the filter states propagate exactly (matrix exponential) with the noise
held over the step, n(k) ~ N(0, π/h), an approximation good while h ≪ τ (h = 5 ms, τ ≈ 1–12 s).
One scale length L is used for the three axes (the GTM's own mask leaves it to the user).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from plant_service.sampling import zoh

N_STATES = 5     # u: 1, v: 2, w: 2


@lru_cache(maxsize=256)
def _filters(tau: float, h: float):
    """Exact step matrices of the u filter and of the v/w filter for time constant τ (cached: τ
    is rounded to 1e-3 s by the caller, far below what changes the spectra)."""
    au, bu = zoh(np.array([[-1 / tau]]), np.array([1 / tau]), h)
    a2, b2 = zoh(np.array([[0.0, 1.0], [-1 / tau ** 2, -2 / tau]]), np.array([0.0, 1.0]), h)
    return au, bu, a2, b2


def step(state: np.ndarray, wind, speed_ftps: float, h: float, rng: np.random.Generator):
    """Advance the filters one step; returns (new state, gust velocity in body axes [ft/s])."""
    v = max(speed_ftps, 1.0)
    length = wind.scale_length_ft
    tau = round(length / v, 3)
    noise = rng.standard_normal(3) * math.sqrt(math.pi / h)
    au, bu, a2, b2 = _filters(tau, h)
    # u: ẋ = −x/τ + n/τ, gust = σ_u √(2L/(πV)) x
    xu = au @ state[:1] + bu * noise[0]
    gust_u = wind.sigma_u_ftps * math.sqrt(2 * length / (math.pi * v)) * xu[0]
    # v, w: ẋ = [[0, 1], [−1/τ², −2/τ]] x + [0, 1] n, gust = σ √(L/(πV)) [1/τ², √3/τ] x
    c2 = math.sqrt(length / (math.pi * v)) * np.array([1 / tau ** 2, math.sqrt(3) / tau])
    xv = a2 @ state[1:3] + b2 * noise[1]
    xw = a2 @ state[3:5] + b2 * noise[2]
    gust = np.array([gust_u, wind.sigma_v_ftps * (c2 @ xv), wind.sigma_w_ftps * (c2 @ xw)])
    return np.concatenate([xu, xv, xw]), gust
