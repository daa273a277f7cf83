"""Chapter 5: the output-feedback MRAC with redundant actuators (ContinuousMracConfig.feedback =
"output", fcc_service.output_feedback) on the linearised GTM (4.4.1), whose elevator and rudder are
split into the GTM's segments: 4 elevator segments with a quarter of the elevator column each, 2
rudder segments with half of the rudder column (the text's 6-segment linear model is not printed;
this split is the stand-in). Δv = H Δv0 drives every segment of a group (5.1.5); a locked segment
holds its value whatever is commanded (5.1.4). The controller is not told which segment failed."""

from __future__ import annotations

import numpy as np
import pytest

from fcc_service import ct_mrac, design, output_feedback
from plant_service import linear_gtm as lg
from plant_service.sampling import zoh

C = lg.OUTPUT_MATRIX
HEALTHY, DAMAGED = lg.continuous(lg.HEALTHY), lg.continuous(lg.WING_TIP_DAMAGE)
H = np.array([[1.0, 0.0]] * 4 + [[0.0, 1.0]] * 2)          # de_l1, de_l2, de_r1, de_r2, dr_u, dr_l
PERIOD_S = 0.02


def _segments(model):
    """(Ad, Bd per segment, fd) of a continuous model with its columns split over the segments."""
    B = np.hstack([model.B[:, [0]] / 4] * 4 + [model.B[:, [1]] / 2] * 2)
    Ad, Bf = zoh(model.A, np.hstack([B, model.f0.reshape(-1, 1)]), PERIOD_S)
    return Ad, Bf[:, :6], Bf[:, 6]


def _controller(**cfg) -> ct_mrac.ContinuousMRAC:
    """§5.4: Wm = diag{(s+2)⁻², (s+1)⁻²} (5.4.1); the rest (text silent) as chapters 3-4, γ = 300."""
    config = ct_mrac.ContinuousMracConfig(**{"a": (2.0, 1.0), "feedback": "output", "gamma": (300.0, 300.0),
                                             "init_fraction": 1.0, **cfg})
    return ct_mrac.ContinuousMRAC(HEALTHY.A, HEALTHY.B, C, PERIOD_S, None, config)


def _fly(ctl, locks, damage_s: float, duration_s: float):
    """Constant r1 = [8π/180, 15π/180] rad (the text is silent on r); locks: (t_s, segment, Δ deg)."""
    plants = {False: _segments(HEALTHY), True: _segments(DAMAGED)}
    r = np.array([8.0, 15.0]) * np.pi / 180
    t = np.arange(int(round(duration_s / PERIOD_S))) * PERIOD_S
    e = np.zeros((t.size, 2))
    x = np.zeros(9)
    for k, tk in enumerate(t):
        step = ctl.step(x, r)
        segments = H @ step.du
        for at_s, segment, value in locks:
            if tk >= at_s:
                segments[segment] = value
        Ad, Bd, fd = plants[tk >= damage_s]
        x = Ad @ x + Bd @ segments + fd
        e[k] = step.e
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e4:
            e[k:] = np.inf
            break
    return t, np.degrees(np.abs(e))


def test_output_feedback_matching_needs_the_observability_index():
    assert output_feedback.observability_index(HEALTHY.A, C) == 5          # docs/theory.md, T16: ν̄0 = 5
    ctl = _controller()
    assert ctl.Theta.shape == (2 * 2 * 4 + 2 + 2 + 1, 2)                     # ω ∈ R^21
    with pytest.raises(design.DesignError, match="observability index"):
        _controller(nu_bound=4)
    with pytest.raises(design.DesignError, match="feedback must be one of"):
        _controller(feedback="observer")
    # the nominal Θ* realises the state-feedback matching: fixed gains track from rest
    t, e_deg = _fly(_controller(adapt=False), locks=(), damage_s=np.inf, duration_s=60.0)
    assert e_deg[t >= 50].max() < 1e-3


@pytest.mark.slow
def test_chapter_5_pattern_1_locked_segments_then_damage_are_compensated():
    """§5.4 pattern 1: at 300 s de_l1, de_r2, dr_u lock at Δ = 3°, −6°, 4°; at 600 s the damage (the
    wing tip of (4.4.1), standing in for the text's left-stabilizer loss): bounded, and e decays
    after each event (Thm 5.3.1), with the transients Remark 5.4.1 expects; fixed gains are left
    with a steady error after the locks."""
    locks = ((300.0, 0, 3.0), (300.0, 3, -6.0), (300.0, 4, 4.0))
    t, e_deg = _fly(_controller(), locks, damage_s=600.0, duration_s=900.0)
    window = lambda a, b: e_deg[(t >= a) & (t < b)].max(axis=0)          # noqa: E731
    assert np.all(window(250, 300) < 1e-3)
    assert np.all(window(300, 350) > 1.0)                                   # the locks are felt
    assert np.all(window(550, 600) < [0.01, 0.5])                          # measured 0.0020°, 0.22°
    assert np.all(np.isfinite(e_deg)) and np.all(window(850, 900) < 0.5 * window(700, 750))
    assert np.all(window(850, 900) < [0.05, 2.0])                          # measured 0.0051°, 0.71°
    t_fixed, e_fixed = _fly(_controller(adapt=False), locks, damage_s=np.inf, duration_s=420.0)
    assert np.all(e_fixed[t_fixed >= 380].max(axis=0) > 10 * window(550, 600))   # 2.1°, 130°, steady
