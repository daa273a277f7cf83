"""Chapter 9's adaptive disturbance rejection (fcc_service.ct_mrac with disturbance_freqs_radps).

Chapter 9 has no simulation study, so the study here is ours, on the chapter-4 model (4.4.1): a
gust d(t) = [2 + 3 sin(1.5 t), 1 + 3 sin(1.5 t + 1)] ft/s in the body w and v air velocities from
100 s, entering as Bd d with Bd = −(the w and v columns of A) (the aerodynamic derivatives: the
air-relative velocity is Δw − w_gust; the kinematic rows have no w or v entry). It satisfies (A5):
each output reaches d through at least two integrations, so ξm(s) Gd(s) is proper. The frequency
1.5 rad/s is known to the law, the amplitudes and phases are not (9.1.2)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fcc_service import ct_mrac, design
from fcc_service.controller import FlightController
from ftc_stack import scenario as scenario_mod
from plant_service import linear_gtm as lg
from plant_service.trim import operating_point
from plant_service.sampling import zoh

pytestmark = pytest.mark.slow      # every test here flies for tens of seconds (scripts/test.sh prints the durations)

C = lg.OUTPUT_MATRIX
HEALTHY = lg.continuous(lg.HEALTHY)
GUST_INPUTS = [lg.STATE_NAMES.index("w_b_ftps"), lg.STATE_NAMES.index("v_b_ftps")]
FREQ_RADPS, ONSET_S, PERIOD_S = 1.5, 100.0, 0.02


def gust_ftps(t: float) -> np.ndarray:
    on = t >= ONSET_S
    return on * np.array([2.0 + 3.0 * np.sin(FREQ_RADPS * t), 1.0 + 3.0 * np.sin(FREQ_RADPS * t + 1.0)])


def fly(config: ct_mrac.ContinuousMracConfig, duration_s: float = 300.0):
    """(4.4.1) ZOH-sampled, the gust held at mid-sample; r = [8°, 15°] from t = 0."""
    A, B = HEALTHY.A, HEALTHY.B
    ctl = ct_mrac.ContinuousMRAC(A, B, C, PERIOD_S, None, config)
    Ad, Bu = zoh(A, B, PERIOD_S)
    _, Bd = zoh(A, -A[:, GUST_INPUTS], PERIOD_S)
    r = np.radians([8.0, 15.0])
    t = np.arange(int(round(duration_s / PERIOD_S))) * PERIOD_S
    x, e_deg = np.zeros(9), np.zeros((t.size, 2))
    for k, tk in enumerate(t):
        step = ctl.step(x, r)
        x = Ad @ x + Bu @ step.du + Bd @ gust_ftps(tk + PERIOD_S / 2)
        e_deg[k] = np.degrees(np.abs(step.e))
    return t, e_deg, ctl


@pytest.fixture(scope="module")
def chapter_9():
    return fly(replace(ct_mrac.DISTURBANCE_REJECTION, disturbance_freqs_radps=(FREQ_RADPS,)))


def test_chapter_9_rejects_a_gust_of_known_frequency(chapter_9):
    """Thm 9.3.1: bounded signals and e → 0 with the disturbance present."""
    t, e_deg, ctl = chapter_9
    assert e_deg[(t >= 90) & (t < ONSET_S)].max() < 1e-3        # tracks before the gust
    assert e_deg[(t >= ONSET_S) & (t < 150)].max() > 5.0        # the gust is felt (not a trivial run)
    assert e_deg[t >= 250].max() < 1e-3                          # and rejected: e → 0
    assert np.all(np.isfinite(ctl.Theta)) and np.abs(ctl.Theta[-3:]).max() > 1e-4   # K3 rows moved


def test_without_the_disturbance_model_the_chapter_4_law_keeps_the_oscillation(chapter_9):
    """The chapter-4 law (constant offset only) with the same gains, and with its own (g = 1,
    γ = 30): neither can cancel the 1.5 rad/s part; chapter 9 ends 1000× below both."""
    t, e9, _ = chapter_9
    last = t >= 250
    for config in (ct_mrac.DISTURBANCE_REJECTION, ct_mrac.ContinuousMracConfig(init_fraction=1.0)):
        _, e4, _ = fly(config)
        assert e4[last].max() > 1.0 and e4[last].max() > 1000 * e9[last].max()


def test_chapter_9_with_the_chapter_4_gains_adapts_too_slowly_to_reject_it():
    """Why DISTURBANCE_REJECTION raises the basis amplitude: at g = 1, γ = 30 the disturbance rows
    barely move in 300 s (ζ = h[Ψ] is 1/64 of Ψ through h = 1/(s + 8)²)."""
    config = ct_mrac.ContinuousMracConfig(init_fraction=1.0, disturbance_freqs_radps=(FREQ_RADPS,))
    t, e_deg, _ = fly(config)
    assert e_deg[t >= 250].max() > 1.0


def test_the_disturbance_model_is_checked():
    A, B = HEALTHY.A, HEALTHY.B
    for bad, match in [({"disturbance_freqs_radps": (-1.0,)}, "positive frequencies"),
                       ({"disturbance_freqs_radps": (1.0,), "feedback": "output"}, "state feedback"),
                       ({"disturbance_basis_amplitude": 0.0}, "amplitude")]:
        with pytest.raises(design.DesignError, match=match):
            ct_mrac.ContinuousMRAC(A, B, C, PERIOD_S, None, ct_mrac.ContinuousMracConfig(**bad))
    ctl = ct_mrac.ContinuousMRAC(A, B, C, PERIOD_S, None, ct_mrac.ContinuousMracConfig(
        disturbance_freqs_radps=(0.5, 2.0)))
    assert ctl.Theta.shape == (9 + 2 + 1 + 4, 2)                 # ω = [Δx, r, Ψ], Ψ = g[1, sin, cos, sin, cos]


def test_the_fcc_flies_chapter_9_from_its_own_table():
    """fcc.law = "disturbance" with [fcc.disturbance]: the fields it leaves out keep
    DISTURBANCE_REJECTION's values, not the chapter-4 law's."""
    text = scenario_mod.variant_text(duration_s=40.0)
    settings = 'law = "disturbance"\ndisturbance = { disturbance_freqs_radps = [1.5] }'
    sc = scenario_mod.parse(text.replace("[fcc]", f"[fcc]\n{settings}") if "[fcc]" in text
                            else text + f"\n[fcc]\n{settings}\n")
    assert sc.loop.disturbance == replace(ct_mrac.DISTURBANCE_REJECTION, disturbance_freqs_radps=(1.5,))
    op = operating_point(lg.LinearGTM(sc.period_s))
    ctl = FlightController(op, sc.loop, sc.fcc)
    assert ctl.mrac.basis_amplitude == 1000.0 and np.allclose(np.abs(np.diag(ctl.mrac.Ds)), 1.0)
    assert ctl.mrac.Theta.shape[0] == 9 + 2 + 3
