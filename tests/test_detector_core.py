"""The chapter-11 damage detector alone (no bus), on the shipped scenario's closed loop."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from detector_service.decision import ONSET_LOOKBACK_WINDOWS, DamageDecision, DecisionConfig, Status
from detector_service.kinematic_bank import UNISOLATED
from ftc_stack import offline
from ftc_stack import scenario as scenario_mod
from plant_service.config import OperatingPointChange

SC = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO)
SETTLE = int(round(SC.detector.damage.settle_s / SC.period_s))
MAX_DELAY_S = 5.0      # documented detection delay bound (persistence 2 s + statistic rise)


def healthy(sc):
    return dataclasses.replace(sc, damage=(), duration_s=120.0)


@pytest.mark.slow
def test_no_damage_decision_in_120_s_of_healthy_flight_with_another_reference():
    """Calibrated on the shipped reference; checked on different excitation phases and amplitudes."""
    ref = SC.reference
    other = tuple((chan[0],) + tuple((0.8 * a, w, 0.0) for a, w, _ in chan[1:]) for chan in ref.sinusoids)
    sc = healthy(dataclasses.replace(SC, reference=dataclasses.replace(ref, sinusoids=other)))
    run = offline.run(sc)
    assert run.decisions == []
    assert run.healthy_statistic[SETTLE:].max() < SC.detector.damage.healthy_threshold


@pytest.mark.slow
def test_damage_is_decided_within_the_documented_delay():
    run = offline.run(dataclasses.replace(SC, duration_s=120.0))
    damage_at = SC.damage[0].at_s
    damaged = [d for d in run.decisions if d[1] == "DAMAGED"]
    assert len(damaged) == 1 and len(run.decisions) == 1
    t_decided, _, onset = damaged[0]
    assert damage_at < t_decided <= damage_at + MAX_DELAY_S
    assert abs(onset - damage_at) <= 0.1
    # Prop. 11.3.2 / 11.3.3 pattern: after the transient the healthy model stays off, the coupled fits
    tail = slice(int(60 / SC.period_s), None)
    assert run.healthy_statistic[tail].min() > SC.detector.damage.healthy_threshold
    assert run.damaged_statistic[tail].max() < SC.detector.damage.damaged_threshold


@pytest.mark.slow
def test_without_rich_excitation_the_healthy_model_absorbs_the_damage():
    """Prop. 11.3.2 needs richness: with only the two manoeuvre sines J1 stays far lower."""
    ref = SC.reference
    poor = dataclasses.replace(ref, sinusoids=tuple(chan[:1] for chan in ref.sinusoids))
    rich_run = offline.run(dataclasses.replace(SC, duration_s=90.0))
    poor_run = offline.run(dataclasses.replace(SC, duration_s=90.0, reference=poor))
    tail = slice(int(60 / SC.period_s), None)
    assert np.median(poor_run.healthy_statistic[tail]) < 0.5 * np.median(rich_run.healthy_statistic[tail])


def cfg(**kw):
    base = dict(window_samples=5, persistence_samples=3, settle_samples=0, healthy_threshold=1.0,
                damaged_threshold=1.0, hysteresis=0.5, coupling_drift=0.0, disturbance_persistence_samples=0,
                hold_samples=0, latch=False, quiet_samples=2)
    base.update(kw)
    return DecisionConfig(**base)


def feed(decision, pairs):
    return [decision.step(np.array([a]), np.array([b])) for a, b in pairs]


def test_decision_rules_persistence_and_latching():
    d = DamageDecision(cfg())
    out = feed(d, [(0.1, 0.1)] * 5 + [(3.0, 0.1)] * 6)
    changes = [(i, o.status) for i, o in enumerate(out) if o.changed]
    assert changes and changes[0][1] == Status.DAMAGED
    assert changes[0][0] - 5 >= 2                       # persistence held before declaring
    assert out[changes[0][0]].onset_sample == 5        # first sample of the excursion
    out = feed(d, [(3.0, 5.0)] * 10)                   # coupled model off after damage: stays latched
    assert all(o.status == Status.DAMAGED for o in out) and not any(o.changed for o in out)


def test_disturbance_blocks_a_damage_decision():
    d = DamageDecision(cfg())
    out = feed(d, [(3.0, 3.0)] * 10)
    assert out[-1].status == Status.DISTURBANCE
    assert all(o.status != Status.DAMAGED for o in out)


def test_coupling_cusum_ignores_a_common_floor_and_decides_on_the_extra_power():
    """Both residuals at a large common floor (noise, turbulence): the windowed J1 rule would call
    it damage, the coupling CUSUM does not; the healthy model's extra power d = 0.5 per sample
    against ν = 0.1 crosses g > η1 = 2 at the 6th sample, persistence 3 in all; onset = the sample after
    g left zero; when the healthy model catches up (d = 0 < ν) g falls from its cap 2 η1 and the
    decision clears."""
    floor = 5.0                                           # ‖S em‖ far above η1 = 2 for both models
    extra = np.sqrt(floor ** 2 + 0.5)                     # ‖S em1‖² − ‖S em2‖² = 0.5
    windowed = feed(DamageDecision(cfg(healthy_threshold=2.0, damaged_threshold=100.0)), [(floor, floor)] * 20)
    assert windowed[-1].status == Status.DAMAGED
    d = DamageDecision(cfg(healthy_threshold=2.0, damaged_threshold=100.0, coupling_drift=0.1))
    out = feed(d, [(floor, floor)] * 20)
    assert all(o.status == Status.HEALTHY and o.healthy_statistic == 0.0 for o in out)
    out = feed(d, [(extra, floor)] * 20)
    changes = [(i, o) for i, o in enumerate(out) if o.changed]
    assert len(changes) == 1 and changes[0][1].status == Status.DAMAGED
    assert changes[0][0] == 5 + 3 - 1 and changes[0][1].onset_sample == 20    # g = 0.4 k: > 2 at k = 6
    assert out[-1].healthy_statistic == pytest.approx(4.0)         # capped at 2 η1
    out = feed(d, [(floor, floor)] * 40)                           # g falls by ν per sample
    cleared = [i for i, o in enumerate(out) if o.changed]
    assert len(cleared) == 1 and out[cleared[0]].status == Status.HEALTHY
    assert 4.0 - 0.1 * (cleared[0] + 1) <= 0.5 * 2.0 + 1e-9       # below hysteresis × η1 when it cleared


def test_a_declared_damage_is_held_for_its_hold_time_once_the_evidence_stops():
    """ν = 0.1, η1 = 2: without a hold g falls from 2 η1 to hysteresis·η1 in 30 samples and the
    damage clears; with hold = 100 samples the cap rises to hysteresis·η1 + ν·100 and the damage is
    held at least 100 samples after the evidence stopped."""
    floor, extra = 5.0, np.sqrt(5.0 ** 2 + 0.5)

    def cleared_after(hold):
        d = DamageDecision(cfg(healthy_threshold=2.0, damaged_threshold=100.0, coupling_drift=0.1,
                               hold_samples=hold))
        feed(d, [(extra, floor)] * 200)                        # evidence long enough to reach any cap
        out = feed(d, [(floor, floor)] * 300)
        return next(i for i, o in enumerate(out) if o.changed and o.status == Status.HEALTHY)

    assert cleared_after(0) < 40
    assert 100 <= cleared_after(100) < 110
    with pytest.raises(ValueError, match="hold_samples"):
        DamageDecision(cfg(healthy_threshold=2.0, damaged_threshold=1.0, hold_samples=-1))


def test_a_latched_damage_stays_declared_and_says_once_that_its_evidence_ended():
    """latch: the decision that would clear (the healthy model has re-adapted) keeps DAMAGED and
    reports evidence_ended at that sample, once, however often the evidence comes back and ends."""
    floor, extra = 5.0, np.sqrt(5.0 ** 2 + 0.5)
    d = DamageDecision(cfg(healthy_threshold=2.0, damaged_threshold=100.0, coupling_drift=0.1, latch=True))
    declared = feed(d, [(extra, floor)] * 200)
    assert [o.status for o in declared if o.changed] == [Status.DAMAGED]
    out = feed(d, ([(floor, floor)] * 300 + [(extra, floor)] * 200) * 2)
    assert all(o.status == Status.DAMAGED and not o.changed for o in out)
    ended = [i for i, o in enumerate(out) if o.evidence_ended]
    assert len(ended) == 1 and ended[0] < 40                # when the unlatched decision clears (test above)
    assert out[ended[0]].healthy_statistic <= 0.5 * 2.0 + 1e-9


def test_coupling_onset_is_the_jump_before_the_evidence_when_there_is_one():
    """A sudden damage: one sample whose extra power alone exceeds η1 (the jump at the onset), the
    coupled model's transient resets g, the steady evidence builds up later; the onset estimate is
    the jump when it lies within ONSET_LOOKBACK_WINDOWS windows before the evidence began, else
    where g left zero."""
    floor = 5.0

    def em1(extra):                                   # ‖S em1‖ for ‖S em1‖² − ‖S em2‖² = extra
        return np.sqrt(floor ** 2 + extra)

    def decide(quiet):
        d = DamageDecision(cfg(healthy_threshold=2.0, damaged_threshold=100.0, coupling_drift=0.1))
        out = feed(d, [(floor, floor)] * 10 + [(em1(3.0), floor)] + [(em1(-5.0), floor)] * 2
                   + [(floor, floor)] * quiet + [(em1(0.5), floor)] * 20)
        return [o for o in out if o.changed]

    near = decide(quiet=2)                            # evidence starts at sample 15, the jump at 10
    assert [o.status for o in near] == [Status.DAMAGED] and near[0].onset_sample == 10
    lookback = ONSET_LOOKBACK_WINDOWS * 5                # windows of 5 samples (cfg)
    within = decide(quiet=lookback - 5)               # the jump lookback − 2 samples back
    assert [o.status for o in within] == [Status.DAMAGED] and within[0].onset_sample == 10
    far = decide(quiet=lookback + 2)                  # evidence starts lookback + 5 samples after the jump
    assert [o.status for o in far] == [Status.DAMAGED] and far[0].onset_sample == 13 + lookback + 2


def test_a_disturbance_must_outlast_its_own_persistence_and_coupling_evidence_wins():
    """A transient that holds J2 up for 5 samples is not a disturbance when one must persist 8; a
    lasting one is, after 8. In CUSUM mode the coupling evidence is damage even while J2 is high
    (the coupled model's re-convergence after the onset)."""
    short = feed(DamageDecision(cfg(disturbance_persistence_samples=8, window_samples=1)),
                 [(3.0, 3.0)] * 5 + [(0.1, 0.1)] * 10)
    assert all(o.status == Status.HEALTHY for o in short)
    lasting = feed(DamageDecision(cfg(disturbance_persistence_samples=8, window_samples=1)), [(3.0, 3.0)] * 10)
    assert [i for i, o in enumerate(lasting) if o.changed] == [7] and lasting[-1].status == Status.DISTURBANCE
    d = DamageDecision(cfg(healthy_threshold=2.0, damaged_threshold=1.0, coupling_drift=0.1,
                           disturbance_persistence_samples=8, window_samples=1))
    out = feed(d, [(np.sqrt(9.0 + 1.0), 3.0)] * 10)             # J2 = 3 > η2, d = 1 per sample
    assert out[-1].status == Status.DAMAGED and not any(o.status == Status.DISTURBANCE for o in out)


def test_settling_inhibits_decisions():
    d = DamageDecision(cfg(settle_samples=20))
    out = feed(d, [(3.0, 0.1)] * 20)
    assert all(not o.changed for o in out)


def test_bad_decision_config_is_refused():
    with pytest.raises(ValueError, match="threshold"):
        cfg(healthy_threshold=0.0).validate()
    with pytest.raises(ValueError, match="window_samples"):
        cfg(window_samples=0).validate()


def test_detector_inputs_are_configured_by_name_and_checked_against_the_operating_point():
    """The healthy blocks (11.2.5) follow the inputs' names: elevator and throttle longitudinal,
    aileron and rudder lateral; an input the model does not have, or a scale per input that does not
    match, is refused with its name."""
    from detector_service.config import DetectorConfig
    from detector_service.core import DamageDetector, DamageSettings
    from plant_service.trim import model_for, operating_point

    cfg = DetectorConfig(period_s=0.03, damage=DamageSettings(1.0, 1.0),
                         inputs=("elevator_deg", "aileron_deg", "rudder_deg", "throttle_frac"),
                         input_scale=(0.2, 0.3, 0.2, 0.1))
    assert cfg.damage.blocks(cfg.inputs) == [([0, 1, 2, 3], [0, 3]), ([4, 5, 6, 7, 8], [1, 2])]
    gtm = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("flight_gtm.toml"))
    det = DamageDetector(operating_point(model_for(gtm.plant_config())), cfg)
    assert det.damaged.blocks[0].theta.shape == (9 + 4 + 1, 9)
    assert det.u0[3] == pytest.approx(0.2017, abs=1e-3)          # throttle at trim, from the trim command
    linear_op = operating_point(model_for(SC.plant_config()))
    with pytest.raises(ValueError, match="aileron_deg"):
        DamageDetector(linear_op, cfg)
    with pytest.raises(ValueError, match="input_scale needs 2"):
        DamageDetector(linear_op, dataclasses.replace(SC.detector, input_scale=(1.0,)))


@pytest.mark.slow
def test_gtm_stabilizer_loss_is_declared_damage_in_noise_and_turbulence():
    """The shipped GTM detection scenario (realistic servos, sensor noise, light turbulence, the
    coupling CUSUM with its multi-seed calibration), left stabilizer lost at 60 s: nothing before the
    onset, damage declared within 5 s after it (persistence 2 s), onset estimated at the loss, and
    held to the end although the healthy model re-adapts within seconds (damage_hold_s, damage_latch)."""
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml"))
    sc = dataclasses.replace(sc, duration_s=70.0, damage=(dataclasses.replace(sc.damage[0], case=6),))
    run = offline.run(sc)
    assert len(run.decisions) == 1 and run.decisions[0][1] == "DAMAGED"
    t_decided, _, onset = run.decisions[0]
    assert 60.0 < t_decided <= 65.0 and abs(onset - 60.0) <= 0.5
    assert run.healthy_statistic[:int(60.0 / sc.period_s)].max() < 0.2 * sc.detector.damage.healthy_threshold


@pytest.mark.slow
def test_case_III_speed_change_raises_nothing_and_the_trim_follows():
    """§11.4.2 case III on the realistic GTM with noise and turbulence: 90 kt to 100 kt at 120 s
    (20 s ramp). No decision, the aircraft ends near the new trim, and the coupling CUSUM stays far
    below its threshold before the ramp (after it the detector is inhibited for ramp + window)."""
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml"))
    sc = dataclasses.replace(sc, duration_s=175.0, damage=(),
                             operating_points=(OperatingPointChange(120.0, 100.0, 20.0),))
    run = offline.run(sc)
    assert run.decisions == [] and run.actuator_events == []
    kt = run.airspeed_ftps / 1.68781
    before, after = kt[int(100 / sc.period_s):int(120 / sc.period_s)], kt[int(160 / sc.period_s):]
    assert after.mean() - before.mean() > 8.0                  # TAS: ≈ 10 kt EAS more at 800 ft
    assert np.degrees(np.abs(run.e[int(120 / sc.period_s):])).max() < 2.0
    assert run.healthy_statistic[SETTLE:int(120 / sc.period_s)].max() < 0.5 * sc.detector.damage.healthy_threshold


def test_operating_schedule_moves_linearly_and_is_checked():
    from ftc_aircraft.operating_point import OperatingSchedule, TrimChange
    from plant_service.linear_gtm import LinearGTM
    from plant_service.trim import operating_point

    op = dataclasses.replace(
        operating_point(LinearGTM(0.02)), state_names=("u_b_ftps", "w_b_ftps", "q_radps", "theta_rad", "v_b_ftps",
                                                       "r_radps", "p_radps", "phi_rad", "psi_rad"),
        x0=np.array([150.0, 8.0] + [0.0] * 7), trim_command={"elevator_deg": 2.0},
        schedule=(TrimChange(10.0, 20.0, 100.0, np.array([170.0, 6.0] + [0.0] * 7), {"elevator_deg": 1.0}),))
    s = OperatingSchedule(op)
    x0, trim, v = s.at(5.0)
    assert x0[0] == 150.0 and trim["elevator_deg"] == 2.0
    x0, trim, v = s.at(20.0)
    assert x0[0] == pytest.approx(160.0) and trim["elevator_deg"] == pytest.approx(1.5)
    assert v == pytest.approx(np.hypot(160.0, 7.0))
    assert s.at(40.0)[0][0] == 170.0 and s.ramp_ends() == [(10.0, 30.0)]
    base = scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml").read_text()
    for bad in ("at_s = 500.0\neas_kts = 100.0", "at_s = 10.0\neas_kts = 300.0",
                "at_s = 10.0\neas_kts = 100.0\nramp_s = 0.0", "at_s = 10.0\neas_kts = 100.0\nspeed = 1"):
        with pytest.raises(scenario_mod.ScenarioError, match="operating_points"):
            scenario_mod.parse(base + f"\n[[operating_points]]\n{bad}\n")
    linear = scenario_mod.DEFAULT_SCENARIO.read_text()
    with pytest.raises(scenario_mod.ScenarioError, match="only the nonlinear GTM"):
        scenario_mod.parse(linear + "\n[[operating_points]]\nat_s = 10.0\neas_kts = 100.0\n")


@pytest.mark.parametrize("channel, fault, final", [
    ("q_radps", {"bias": 0.002}, ("q_radps", "bias")),                             # 0.11 °/s gyro bias
    ("theta_rad", {"gain": 1.1}, ("theta_rad", "gain")),
])
@pytest.mark.slow
def test_gtm_sensor_faults_are_isolated_on_the_kinematic_rows(channel, fault, final):
    """The shipped GTM detection scenario (noise, turbulence, manoeuvre), the kinematic bank with its
    calibrated thresholds and isolation confidence: nothing before the fault at 60 s, detected within
    20 s, no sensor named but the faulty one: the q bias is named; the θ gain, which a q bias
    explains alike at first, is UNISOLATED, then named by the navigation rows (without them it
    was isolated to the pitch axis only, θ or q gain: test_kinematic_bank). On the shipped FCC
    (heading loop, adaptation weights) the θ gain's evidence lapses once (cleared at 87 s, named
    again at 101 s): a cleared decision (None) may come between, never another sensor."""
    from plant_service.faults import SensorFault
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml"))
    sc = dataclasses.replace(sc, duration_s=110.0, damage=(), faults=sc.faults + (
        scenario_mod.FaultEvent("sensor", channel, SensorFault(**fault), 60.0),))
    run = offline.run(sc)
    assert run.kinematic_decisions and all(t > 60.0 for t, *_ in run.kinematic_decisions)
    assert all(named in (final, UNISOLATED, None) for _t, named, *_ in run.kinematic_decisions)
    assert run.kinematic_decisions[-1][1] == final and run.kinematic_decisions[0][0] < 80.0


@pytest.mark.slow
@pytest.mark.parametrize("case, surface", [(1, "rudder_deg"), (5, "elevator_deg")])
def test_gtm_damage_inside_a_block_is_seen_as_lost_effectiveness(case, surface):
    """Damage cases 1 (rudder off) and 5 (left elevator off) stay inside one block of the healthy
    model, so the coupling rule cannot see them; the least-squares effectiveness of the surface on
    its own axis collapses: declared within 40 s, no other surface named, nothing before the damage.
    (Within 20 s on the FCC before its heading loop; the shipped one moves the rudder and the
    elevator less: 31.5 s and 24.9 s. The damage front does not see case 1 and needs 7-9 s for
    case 5: docs/results/campaigns/detector_gtm.)"""
    sc = scenario_mod.load(scenario_mod.DEFAULT_SCENARIO.with_name("detect_gtm.toml"))
    assert sc.detector.effectiveness.ratio                          # shipped on
    sc = dataclasses.replace(sc, duration_s=100.0, damage=(dataclasses.replace(sc.damage[0], case=case, at_s=60.0),))
    events = offline.run(sc).effectiveness_events
    assert events and events[0][1:3] == (surface, True) and 60.0 < events[0][0] < 100.0
    ratio = sc.detector.effectiveness.ratio[sc.detector.effectiveness.inputs.index(surface)]
    assert {e[1] for e in events} == {surface} and events[0][3] < ratio and 55.0 <= events[0][4] <= events[0][0]


@pytest.mark.slow
def test_gtm_flap_loss_at_100_kt_raises_no_sensor_alert():
    """detector_gtm.toml's 100 kt flap loss (damage at 60 s), healthy sensors: the damage is declared
    and the kinematic bank names nothing. With the envelope's acceleration limit at 1 rad/s² it
    skipped 152 samples of the damaged aircraft's roll ringing, each breaking the telescoping of the
    attitude noise, and raised "SENSOR q_radps bias" at 133.2 s (README)."""
    from ftc_stack.campaign import spec
    campaign = spec.load(Path(__file__).parents[1] / "campaigns" / "detector_gtm.toml")
    entry = next(c for c in campaign.scenarios if c.name == "100 kt: left outboard flap off (case 3)")
    run = offline.run(dataclasses.replace(entry.scenario, duration_s=150.0))
    assert [d[1] for d in run.decisions] == ["DAMAGED"] and run.decisions[0][0] > 60.0
    assert run.kinematic_decisions == []
