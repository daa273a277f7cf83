"""A bank of damage hypotheses tested on one-step innovations (pure): the candidate fast front of
damage detection (issue 28), measured by bench/damage_front_study.py; not yet part of
DetectorSystem.

Each hypothesis c is a sampled model of the aircraft about the healthy trim, c = 0 the healthy one
and c = 1 … the damage cases ("discretise, then linearise", (7.2.7)–(7.2.9), of the damaged plant
at the healthy trim):

    Δx(k+1) = A_c Δx(k) + B_c Δu(k+1) + f_c,    Δu(k+1): the measured surfaces over (k, k+1]

Its innovation r_c(k) = Δx(k+1) − A_c Δx(k) − B_c Δu(k+1) − f_c, on the force and moment rows.
With r_c taken as white and Gaussian of the per-row spread σ the healthy model's innovations have in
nominal flight (fixed, or a running estimate that follows the turbulence), the log-likelihood ratio
of hypothesis c against the healthy one is

    ℓ_c(k) = ½ Σ_j (r_0,j(k)² − r_c,j(k)²) / σ_j²

and a CUSUM S_c(k) = max(0, S_c(k−1) + ℓ_c(k) − ν) accumulates it (Page's test; the drift ν takes up
what the white-noise reading leaves out: turbulence and the linearisation error are coloured). A
hypothesis whose S_c passes its threshold h_c is an alarm; the case named is the one whose summed
ℓ_c over an isolation window after the alarm is the largest (the most likely model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Hypothesis:
    name: str
    A: np.ndarray            # (n, n)
    B: np.ndarray            # (n, m)
    f: np.ndarray            # (n,)


def innovations(h: Hypothesis, dx: np.ndarray, du: np.ndarray, rows) -> np.ndarray:
    """r(k) for k = 0 … N−2 of a recorded flight: dx (N, n) states about trim, du (N, m) the
    surfaces reported with each state (held over the interval before it), about trim."""
    return (dx[1:] - dx[:-1] @ h.A.T - du[1:] @ h.B.T - h.f)[:, rows]


def running_spread(healthy_innovations: np.ndarray, initial: np.ndarray, time_constant_samples: float) -> np.ndarray:
    """σ_j(k) from the healthy model's innovations before sample k: an exponentially weighted RMS
    of time constant τ, from `initial` (the calibration's σ). The ambient turbulence sets the spread;
    with it ℓ_c keeps one scale in calm and in rough air. (N−1, rows)."""
    alpha = 1.0 / time_constant_samples
    var = np.asarray(initial, dtype=float) ** 2
    out = np.empty_like(healthy_innovations)
    for k, r in enumerate(healthy_innovations):
        out[k] = var
        var = (1.0 - alpha) * var + alpha * r ** 2
    return np.sqrt(out)


def log_likelihood_ratios(healthy: Hypothesis, damaged: list[Hypothesis], dx: np.ndarray, du: np.ndarray,
                          sigma: np.ndarray, rows) -> np.ndarray:
    """ℓ_c(k), (hypotheses, N−1); sigma per row, or per sample and row (running_spread)."""
    r0 = innovations(healthy, dx, du, rows) / sigma
    return np.array([0.5 * (r0 ** 2 - (innovations(h, dx, du, rows) / sigma) ** 2).sum(axis=1) for h in damaged])


def cusum(llr: np.ndarray, drift: float) -> np.ndarray:
    """S_c(k) = max(0, S_c(k−1) + ℓ_c(k) − ν), S_c(−1) = 0, per hypothesis (row of llr)."""
    out = np.empty_like(llr)
    s = np.zeros(llr.shape[0])
    for k in range(llr.shape[1]):
        s = np.maximum(0.0, s + llr[:, k] - drift)
        out[:, k] = s
    return out


def first_alarm(statistic: np.ndarray, thresholds: np.ndarray, start: int = 0) -> int | None:
    """The first sample ≥ start at which any hypothesis' S_c exceeds its h_c."""
    above = np.flatnonzero((statistic[:, start:] > thresholds[:, None]).any(axis=0))
    return int(above[0]) + start if len(above) else None


def isolate(llr: np.ndarray, alarm: int, window: int) -> int:
    """The index of the most likely hypothesis over [alarm, alarm + window)."""
    return int(np.argmax(llr[:, alarm:alarm + window].sum(axis=1)))
