"""Alert rate limiting: a flapping decision cannot flood the bus, and the last word is right."""

import pytest

from detector_service.alerts import AlertRateLimiter


def test_a_flapping_decision_is_limited_and_its_last_state_still_goes_out():
    lim = AlertRateLimiter("HEALTHY", max_alerts=3, window_s=10.0)
    sent = []
    status = "HEALTHY"
    for k in range(100):                            # flips every 0.1 s for 10 s
        t = 0.1 * k
        status = "DAMAGED" if status == "HEALTHY" else "HEALTHY"
        lim.offer(status, (t, status))
        out = lim.due(t)
        if out:
            sent.append(out)
    assert len(sent) == 3 and [s for _, s in sent] == ["DAMAGED", "HEALTHY", "DAMAGED"]
    assert lim.suppressed == 96                      # and the last one (HEALTHY at 9.9 s) waits
    lim.offer("HEALTHY", (10.0, "HEALTHY"))          # settles, overtaking it; the window frees 10 s after the first
    assert lim.suppressed == 97
    assert lim.due(10.05) == (10.0, "HEALTHY")
    assert lim.due(30.0) is None                     # nothing waiting


def test_a_change_that_returns_before_it_could_go_out_is_dropped():
    lim = AlertRateLimiter("HEALTHY", max_alerts=1, window_s=10.0)
    lim.offer("DAMAGED", "d1")
    assert lim.due(1.0) == "d1"
    lim.offer("HEALTHY", "h1")                       # budget spent: waits
    assert lim.due(2.0) is None
    lim.offer("DAMAGED", "d2")                       # back to what was published: nothing to say
    assert lim.due(12.0) is None and lim.suppressed == 2


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="max_alerts >= 1"):
        AlertRateLimiter("HEALTHY", max_alerts=0)


def test_a_damage_decision_with_failed_surfaces_is_reported_as_their_coupling():
    from detector_service.alerts import damage_text
    structural, text = damage_text(62.1, 60.06, set())
    assert structural and text.startswith("DAMAGE") and "60.06" in text
    structural, text = damage_text(62.1, 60.06, {"ELRIB", "AILL"})
    assert not structural and "COUPLING" in text and "AILL,ELRIB" in text and len(text) <= 50
