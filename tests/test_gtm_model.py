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


def test_linmodel_settle_reproduces_the_printed_wing_tip_model(tmp_path):
    """`ftc linearize --damage 4 --linmodel-settle`: GTM_DesignSim's linmodel procedure (0.1 s of
    flight with the damage on, then the Jacobians there; f0 = x0 − x(0.1 s)) gives the dissertation's
    (A2, B2, f0) of (4.4.1) for the 25 % wing-tip loss (2009 mass properties, 90 kt, γ = 1°): every
    printed entry of magnitude ≥ 0.05 within 3 %. f0 is printed to two decimals: its entries are
    held to 3 % or to half the last printed digit (q: −0.0949 prints as −0.09)."""
    import json

    from ftc_stack import cli
    scenario = tmp_path / "gtm2009.toml"
    scenario.write_text('[scenario]\nname = "linmodel"\nmodel = "gtm"\nperiod_s = 0.02\nduration_s = 1.0\n'
                        '[plant]\nparameter_set = "2009"\neas_kts = 90.0\naltitude_ft = 800.0\ngamma_deg = 1.0\n'
                        '[detector]\ncalibration = "gtm_90kt"\n')
    out = tmp_path / "lin.json"
    assert cli.main(["linearize", "--scenario", str(scenario), "--damage", "4", "--linmodel-settle",
                     "-o", str(out)]) == 0
    lin = json.loads(out.read_text())
    assert lin["settle_s"] == 0.1 and lin["f0_is"] == "x0 - x(settle_s)"
    for key, printed, floor in (("A", lg.A2, 0.0), ("B", lg.B2, 0.0), ("f0", lg.F0_DAMAGED, 0.005)):
        ours, big = np.array(lin[key]), np.abs(printed) >= 0.05
        assert np.all(np.abs(ours[big] - printed[big]) <= np.maximum(0.03 * np.abs(printed[big]), floor)), key
    # at the held trim instead (the default), f0 is the derivative f(x0, u0): far from the printed one
    held = json.loads(out.read_text()) if cli.main(["linearize", "--scenario", str(scenario), "--damage", "4",
                                                    "-o", str(out)]) == 0 else None
    assert held["settle_s"] == 0.0 and abs(held["f0"][6] - lg.F0_DAMAGED[6]) > 5.0
    assert cli.main(["linearize", "--scenario", str(scenario), "--linmodel-settle", "0.1", "--discrete"]) == 2
