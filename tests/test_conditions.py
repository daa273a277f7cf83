"""Design conditions (A1)-(A4) of the §7.3 MRAC, and the sampled models they are checked on."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fcc_service import design
from ftc_aircraft import conditions
from fcc_service.mrac import DiscreteMRAC, MracConfig
from ftc_stack import scenario as scenario_mod
from plant_service import linear_gtm
from plant_service.sampling import zoh, zoh_with_delay

ROOT = Path(__file__).resolve().parents[1]
C_THETA_PSI = np.zeros((2, 9))
C_THETA_PSI[0, 3] = C_THETA_PSI[1, 8] = 1.0


def test_the_hand_written_linear_analysis_gives_python_controls_results():
    """ZOH sampling bit for bit, the transmission zeros, controllability and observability, on the
    linearized GTM and on the realistic GTM's design models (servos and loop delay: 15 states, two of
    them unobservable without a rudder)."""
    import warnings
    import control

    warnings.filterwarnings("ignore", category=RuntimeWarning)       # python-control's division for that NaN
    healthy = linear_gtm.continuous(linear_gtm.HEALTHY)
    A, B = zoh(healthy.A, healthy.B, 0.02)
    sampled = control.c2d(control.ss(healthy.A, healthy.B, C_THETA_PSI, 0), 0.02, "zoh")
    assert np.array_equal(A, sampled.A) and np.array_equal(B, sampled.B)
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("flight_gtm.toml"))
    models = {"linear": (A, B, C_THETA_PSI), **sc.design_models(realistic=True)}
    for name, (A, B, C) in models.items():
        theirs = control.ss(A, B, C, 0).zeros()        # without a rudder: one NaN among them (an infinite zero)
        np.testing.assert_allclose(conditions.transmission_zeros(A, B, C),
                                   np.sort_complex(theirs[np.isfinite(theirs)]), rtol=1e-9, atol=1e-12)
        n = A.shape[0]
        assert conditions.controllable(A, B) == (np.linalg.matrix_rank(control.ctrb(A, B)) == n), name
        assert conditions.observable(A, C) == (np.linalg.matrix_rank(control.obsv(A, C)) == n), name
    assert not conditions.observable(*models["1 Rudder Off"][::2])      # the check can say no


def test_the_linear_gtm_satisfies_every_condition_with_the_printed_sampling_zeros():
    """docs/theory.md, T14: at T = 0.02 s the ZOH sampling zeros are ≈ −0.988 and −0.969, all inside."""
    for case in (0, 1):
        m = linear_gtm.discrete(case, 0.02)
        r = conditions.check(m.A, m.B, C_THETA_PSI)
        assert r.ok and r.relative_degrees == [1, 1] and r.minor_signs == [-1, 1]
        negative = sorted(z.real for z in r.zeros if z.real < 0)
        assert negative == pytest.approx([-0.988, -0.97], abs=0.003)
        assert r.max_zero_modulus < 1


def test_zeros_are_those_of_a_known_transfer_function():
    # G(z) = (z − 0.5)(z + 2) / ((z − 0.1)(z − 0.2)(z − 0.3)) in controllable canonical form
    num = np.poly([0.5, -2.0])
    den = np.poly([0.1, 0.2, 0.3])
    A = np.array([[-den[1], -den[2], -den[3]], [1, 0, 0], [0, 1, 0]])
    B = np.array([[1.0], [0], [0]])
    C = np.array([num])
    z = conditions.transmission_zeros(A, B, C)
    assert sorted(z.real) == pytest.approx([-2.0, 0.5])
    r = conditions.check(A, B, C)
    assert any(p.startswith("(A1)") and "-2" in p for p in r.problems)


def test_each_failing_condition_is_named():
    m = linear_gtm.discrete(0, 0.02)
    uncontrollable = np.block([[m.A, np.zeros((9, 1))], [np.zeros((1, 9)), np.array([[0.5]])]])
    B = np.vstack([m.B, np.zeros((1, 2))])
    C = np.hstack([C_THETA_PSI, np.zeros((2, 1))])
    assert "(A2): (A, B) is not controllable" in conditions.check(uncontrollable, B, C).problems
    driven_unseen = B.copy()
    driven_unseen[9] = [1.0, 0.0]                  # the extra mode is driven, but nothing sees it
    r = conditions.check(uncontrollable, driven_unseen, C)
    assert r.controllable and "(A2): (A, C) is not observable" in r.problems
    # relative degree 2: an output that does not see the input in one step
    A2 = np.array([[1.0, 0.02], [0.0, 1.0]])
    B2 = np.array([[0.0], [0.02]])
    assert any("(A3)" in p and "[2]" in p for p in conditions.check(A2, B2, np.array([[1.0, 0.0]])).problems)
    # (A4) across cases: a damage case that flips a minor's sign
    flipped = (m.A, m.B @ np.diag([-1.0, 1.0]), C_THETA_PSI)
    _, cross = conditions.check_cases({"nominal": (m.A, m.B, C_THETA_PSI), "flipped": flipped})
    assert cross and "flipped" in cross[0] and cross[0].startswith("(A4)")


@pytest.mark.parametrize("delay_s", [0.0, 0.005, 0.02, 0.03, 0.047])
def test_zoh_with_a_loop_delay_is_exact(delay_s):
    """Against a fine simulation of ẋ = a x + b u(t − τ) with u held over each sample."""
    a = np.array([[-1.0, 0.5], [0.0, -3.0]])
    b = np.array([[0.0], [2.0]])
    T, fine = 0.02, 400
    A, B = zoh_with_delay(a, b, T, delay_s)
    u = np.random.default_rng(0).normal(size=40)
    ad, bd = zoh(a, b, T / fine)
    x, z = np.zeros(2), np.zeros(A.shape[0])
    for k in range(40):
        for i in range(fine):
            j = int(np.floor((k * T + i * T / fine - delay_s) / T + 1e-9))
            x = ad @ x + bd[:, 0] * (u[j] if j >= 0 else 0.0)
        z = A @ z + B[:, 0] * u[k]
        assert np.allclose(z[:2], x, atol=1e-12)


def test_the_realistic_gtm_breaks_a1_and_a3_as_the_feasibility_study_found():
    """5 Hz servos and 30 ms of loop delay at T = 0.02 s: relative degree 2 and a zero far outside the
    unit circle (docs/theory.md, F1: the dissertation's configuration diverges at any gain)."""
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("case1_gtm_ideal.toml"))
    ideal, _ = conditions.check_cases(sc.design_models(realistic=False))
    realistic, _ = conditions.check_cases(sc.design_models(realistic=True))
    names = [r.name for r in ideal]
    assert names[0] == "nominal" and len(names) == 7
    ok = {r.name: r.ok for r in ideal}
    assert ok["nominal"] and ok["4 Left Wingtip(25%) Off"] and not ok["1 Rudder Off"]   # no rudder: Kp singular
    nominal = realistic[0]
    assert nominal.relative_degrees == [2, 2] and nominal.max_zero_modulus > 10
    assert any(p.startswith("(A1)") for p in nominal.problems)


def test_the_fcc_refuses_a_model_that_breaks_a_condition():
    m = linear_gtm.discrete(0, 0.02)
    with pytest.raises(design.DesignError, match=r"\(A1\)"):
        # a non-minimum-phase output: θ minus a multiple of its rate that puts a zero outside
        C = C_THETA_PSI.copy()
        C[0, 2] = -0.5
        DiscreteMRAC(m.A, m.B, C, [-1, 1], MracConfig())


@pytest.mark.slow
def test_ftc_check_prints_the_table_and_says_by_its_exit_code():
    run = lambda *a: subprocess.run([sys.executable, "-m", "ftc_stack.cli", "check", *a], capture_output=True,  # noqa: E731
                                    text=True, cwd=ROOT, timeout=120)
    good = run("--scenario", str(scenario_mod.DEFAULT_SCENARIO))
    assert good.returncode == 0 and "| nominal | 0.9988 |" in good.stdout
    bad = run("--scenario", str(scenario_mod.DEFAULT_SCENARIO.with_name("case1_gtm_ideal.toml")),
              "--actuators", "realistic")
    assert bad.returncode == 1 and "nominal: (A1): transmission zeros on or outside the unit circle" in bad.stdout
    assert run("--operating-point", "/nonexistent.json").returncode == 2


@pytest.mark.slow
def test_ftc_check_reads_any_linearization_from_a_models_file(tmp_path):
    """--save writes the models checked; --models checks a file of them (any linearization)."""
    run = lambda *a: subprocess.run([sys.executable, "-m", "ftc_stack.cli", "check", *a], capture_output=True,  # noqa: E731
                                    text=True, cwd=ROOT, timeout=120)
    saved = tmp_path / "models.json"
    first = run("--scenario", str(scenario_mod.DEFAULT_SCENARIO), "--save", str(saved))
    again = run("--models", str(saved))
    assert first.returncode == again.returncode == 0
    assert first.stdout.splitlines()[2:] == again.stdout.splitlines()[2:]          # the same table
    import json
    data = json.loads(saved.read_text())
    data["models"]["nominal"]["C"][0][2] = -0.5                                    # a non-minimum-phase output
    saved.write_text(json.dumps(data))
    bad = run("--models", str(saved))
    assert bad.returncode == 1 and "nominal: (A1)" in bad.stdout
    data["models"]["nominal"]["A"] = [[1.0, 2.0]]
    saved.write_text(json.dumps(data))
    broken = run("--models", str(saved))
    assert broken.returncode == 2 and "model 'nominal': A must be n×n" in broken.stderr


def test_outputs_as_combinations_of_states():
    names = ("u_b_ftps", "w_b_ftps", "q_radps", "theta_rad", "v_b_ftps", "r_radps", "p_radps", "phi_rad", "psi_rad")
    C = conditions.output_matrix("theta_rad + 0.5*q_radps; psi_rad - 2*r_radps; -phi_rad", names)
    assert C.shape == (3, 9)
    assert (C[0, 3], C[0, 2], C[1, 8], C[1, 5], C[2, 7]) == (1.0, 0.5, 1.0, -2.0, -1.0)
    assert np.count_nonzero(C) == 5
    with pytest.raises(ValueError, match="unknown state 'alpha'"):
        conditions.output_matrix("alpha", names)


def test_blended_outputs_with_the_delay_a_whole_sample_satisfy_the_conditions_on_the_realistic_gtm():
    """docs/theory.md, F1, on the checker's evidence: y = [θ + 0.5q, ψ + 0.5r], servos and 30 ms of
    delay at T = 0.03 s: relative degree 2 (interactor z²), zeros inside, Kp signs as nominal for
    the damage cases that keep the rudder; rudder or tail off still fail."""
    import dataclasses
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("case1_gtm_ideal.toml"))
    sc = dataclasses.replace(sc, period_s=0.03)
    models = sc.design_models(realistic=True, outputs="theta_rad + 0.5*q_radps; psi_rad + 0.5*r_radps")
    reports, cross = conditions.check_cases(models, interactor_degree=2)
    ok = {r.name.split()[0]: r.ok for r in reports}
    assert ok == {"nominal": True, "1": False, "2": False, "3": True, "4": True, "5": True, "6": True}
    assert reports[0].relative_degrees == [2, 2] and reports[0].max_zero_modulus < 1 and not cross
