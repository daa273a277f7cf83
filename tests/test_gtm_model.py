"""Nonlinear GTM T2 model core: trim and linearization against the dissertation's numbers.

2009 AirSTAR mass properties, 90 kt EAS, 800 ft, γ = 1° (AERO_MODEL.md, Validation). States
[u w q θ v r p φ ψ], inputs elevator (all four segments) and rudder (both) in degrees.
"""

import numpy as np
import pytest

from ftc_aircraft import conditions
from plant_service import linear_gtm as lg
from plant_service.gtm import trim as tr
from plant_service.gtm.model import GTM

DISSERTATION_ORDER = [0, 2, 4, 10, 1, 5, 3, 9, 11]      # from GTM [u v w p q r lat lon h φ θ ψ]
INPUTS = {"elevator": {k: 1.0 for k in ("ELLOB", "ELLIB", "ELRIB", "ELROB")},
          "rudder": {"RUDU": 1.0, "RUDL": 1.0}}


@pytest.fixture(scope="module")
def gtm2009():
    return GTM("2009")


def linearize(model, eas_kts, damage_case=0):
    point = tr.trim(model, eas_kts, 800.0, 1.0)
    controls = tr.grouped_controls(point.elevator_deg, point.aileron_deg, point.rudder_deg, point.throttle_pct)
    A, B, f0 = tr.jacobians(model, point.x, controls, INPUTS, damage_case)
    i = DISSERTATION_ORDER
    return point, A[np.ix_(i, i)], B[i], f0[i]


def test_trim_residual_is_tiny(gtm2009):
    point = tr.trim(gtm2009, 90.0, 800.0, 1.0)
    assert point.residual < 1e-6
    assert 2.0 < point.alpha_deg < 4.0 and 0.0 < point.throttle_pct < 100.0


def test_90_kt_linearization_matches_dissertation_A1_B1(gtm2009):
    _, A, B, _ = linearize(gtm2009, 90.0)
    for ours, theirs in ((A, lg.A1), (B, lg.B1)):
        big = np.abs(theirs) >= 0.05
        np.testing.assert_allclose(ours[big], theirs[big], rtol=0.03)
    kp = lg.OUTPUT_MATRIX @ A @ B
    np.testing.assert_allclose(np.diag(kp), [-1.086, -0.596], rtol=0.02)


def test_100_kt_kp_matches_chapter_11(gtm2009):
    _, A, B, _ = linearize(gtm2009, 100.0)
    kp = lg.OUTPUT_MATRIX @ A @ B
    np.testing.assert_allclose(np.diag(kp), [-1.348, -0.737], rtol=0.02)
    assert np.abs(kp - np.diag(np.diag(kp))).max() < 0.01


def test_wing_damage_couples_the_blocks_and_keeps_kp_signs(gtm2009):
    _, A_h, B_h, _ = linearize(gtm2009, 90.0)
    _, A_d, B_d, f0 = linearize(gtm2009, 90.0, damage_case=4)
    # (11.2.6): lateral rows see longitudinal states and the elevator; ṗ/w, ṗ/q, ṗ/δe appear
    for row, col in ((6, 1), (6, 2)):
        assert abs(A_d[row, col]) > 10 * max(abs(A_h[row, col]), 1e-3)
    assert abs(B_d[6, 0]) > 0.1 and B_h[6, 0] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose([A_d[6, 1], A_d[6, 2], B_d[6, 0]], [lg.A2[6, 1], lg.A2[6, 2], lg.B2[6, 0]], rtol=0.05)
    kp_h, kp_d = lg.OUTPUT_MATRIX @ A_h @ B_h, lg.OUTPUT_MATRIX @ A_d @ B_d
    assert conditions.leading_minor_signs(kp_d) == conditions.leading_minor_signs(kp_h) == [-1, 1]
    # the true derivative offset f(x0, u0) at the held trim (AERO_MODEL.md Validation): ṗ ≈ −6 rad/s²
    assert f0[6] == pytest.approx(-6.04, rel=0.02) and f0[1] == pytest.approx(2.70, rel=0.02)


def test_trim_fails_cleanly_below_stall(gtm2009):
    with pytest.raises(tr.TrimError, match="no wings-level trim at 20.0 kt"):
        tr.trim(gtm2009, 20.0, 800.0, 1.0)


def test_unknown_parameter_set_is_refused():
    with pytest.raises(ValueError, match="parameter set"):
        GTM("1999")
