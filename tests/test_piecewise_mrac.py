"""Chapter 10: output-feedback MRAC for a piecewise-linear plant (fcc_service.piecewise_mrac).

The chapter has no simulation study. What it proves (Thm 10.3.1, (10.3.20)): bounded signals and a
mean-square tracking error growing with the number of switches only, under slow switching, with the
mode χ known. The study here: the linearised GTM (4.4.1) as mode 0, and the same aircraft with
23 % more control effectiveness as mode 1 (the dynamic-pressure ratio (100/90)² of a 90 → 100 kt
change, a stand-in: the text prints no second model), switched every 100 s."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fcc_service import ct_mrac
from fcc_service.controller import FlightController, LoopConfig
from fcc_service.parameters import Parameters
from fcc_service.piecewise_mrac import PiecewiseMRAC
from plant_service import linear_gtm as lg
from plant_service.trim import operating_point
from ftc_aircraft.operating_point import TrimChange
from plant_service.sampling import zoh

C = lg.OUTPUT_MATRIX
HEALTHY = lg.continuous(lg.HEALTHY)
MODES = [(HEALTHY.A, HEALTHY.B), (HEALTHY.A, 1.23 * HEALTHY.B)]
PERIOD_S = 0.02
CONFIG = ct_mrac.ContinuousMracConfig(a=(2.0, 1.0), gamma=(300.0, 300.0), init_fraction=1.0, feedback="output")


def _fly(ctl, duration_s: float = 300.0, dwell_s: float = 100.0):
    """§7.4.2 case I's sinusoidal reference; the plant in mode ⌊t / dwell⌋ mod 2, told to the law."""
    plants = [zoh(A, B, PERIOD_S) for A, B in MODES]
    t = np.arange(int(round(duration_s / PERIOD_S))) * PERIOD_S
    e = np.zeros((t.size, 2))
    x = np.zeros(9)
    for k, tk in enumerate(t):
        mode = int(tk // dwell_s) % 2
        if isinstance(ctl, PiecewiseMRAC):
            ctl.set_mode(mode)
        step = ctl.step(x, np.array([4.0, -8.0]) * np.pi / 180 * np.sin([0.1 * tk, 0.15 * tk]))
        Ad, Bd = plants[mode]
        x = Ad @ x + Bd @ step.du
        e[k] = np.degrees(np.abs(step.e))
    return t, e


@pytest.mark.slow
def test_per_mode_parameters_switch_cleanly_where_one_model_does_not():
    ctl = PiecewiseMRAC(MODES, C, PERIOD_S, CONFIG)
    t, e = _fly(ctl)
    settled = (t % 100.0) >= 25.0                                           # 25 s into each dwell
    assert np.all(e.max(axis=0) < [0.2, 0.2])                              # switches included (0.10°)
    assert np.all(e[settled].max(axis=0) < [0.005, 0.03])                  # measured 0.0016°, 0.021°
    # the text's normalisation m² = 1 + ms, ṁs = −2δ0 ms + ‖Δu‖² + ‖Δy‖² (10.3.17): grown from 0
    assert ctl.ms > 0
    # chapter 5's law with the mode-0 model alone, on the same flight
    t1, e1 = _fly(ct_mrac.ContinuousMRAC(*MODES[0], C, PERIOD_S, None, CONFIG))
    after_switch = (t1 >= 100) & (t1 < 200)
    assert e1[after_switch, 1].max() > 100 * e[after_switch, 1].max()       # 436° against 0.096°
    assert np.all(e1[settled & (t1 >= 100)].max(axis=0) > 5 * e[settled & (t >= 100)].max(axis=0))


def test_the_fcc_switches_modes_with_the_scheduled_operating_point():
    op = operating_point(lg.LinearGTM(PERIOD_S))
    faster = op.x0.copy()
    faster[0] *= 100.0 / 90.0                                              # u_b at 100 kt
    op = replace(op, schedule=(TrimChange(10.0, 5.0, 100.0, faster, {}, op.A,
                                          dict(zip(op.input_names, 1.23 * op.B.T))),))
    ctl = FlightController(op, LoopConfig(law="piecewise", continuous=CONFIG))
    assert isinstance(ctl.mrac, PiecewiseMRAC) and len(ctl.mrac.Theta) == 2
    assert not np.allclose(ctl.mrac.Theta0[0], ctl.mrac.Theta0[1])          # each mode its own design
    speed = lambda x: float(np.linalg.norm(x[[0, 1, 4]]))                  # noqa: E731
    ctl.move_trim(0.4 * op.x0 + 0.6 * faster, {}, 0.4 * speed(op.x0) + 0.6 * speed(faster))
    assert ctl.mrac.mode == 1                                               # nearer the 100 kt trim
    ctl.move_trim(op.x0, {}, speed(op.x0))
    assert ctl.mrac.mode == 0
    params = Parameters(ctl)
    assert params.set("FTC_GAMMA_SCL", 0.5) is None
    assert all(np.allclose(d, 0.5 * d0) for d, d0 in zip(ctl.mrac.Ds, ctl.mrac._Ds_design))
