from ftc_bus.lockstep import SampleTracker


def test_sample_tracker_counts_gaps_and_refuses_repeats():
    t = SampleTracker(20_000)
    assert [t.observe(x) for x in (0, 20_000, 80_000)] == [0, 0, 2]
    assert t.observe(80_000) is None and t.observe(40_000) is None
    assert (t.received, t.missed, t.newest_usec) == (3, 2, 80_000)
