"""The loop's timing helpers (bruce_common.timing): the report scheduler that keeps reports in the slack of the
control period, the whole-run latency histogram, the rolling percentiles and the event trace that
scripts/trace_latency.py reads."""

import numpy as np
import pytest

from bruce_common.timing import SIM_PUB, EventTrace, Housekeeping, LatencyHistogram, Rolling, StaleWatch


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _scheduler(costs: dict, periods: dict):
    """A Housekeeping on a fake clock whose jobs take ``costs[name]`` seconds each and log their runs."""
    clock = FakeClock()
    hk = Housekeeping(clock=clock)
    ran = []

    def job(name):
        def fn():
            ran.append((name, clock.t))
            clock.t += costs[name]
        return fn
    for name, period in periods.items():
        hk.every(period, job(name))
    return hk, clock, ran


def test_reports_run_one_per_tick_most_overdue_first_and_only_after_they_are_due():
    hk, clock, ran = _scheduler({"a": 0.0, "b": 0.0}, {"a": 0.1, "b": 1.0})
    clock.t = 0.05
    assert not hk.run_one() and ran == []  # nothing due yet
    clock.t = 3.0  # both overdue: a (due at 0.1) by 2.9 s, b (due at 1.125, staggered) by 1.875 s
    assert hk.run_one()
    assert ran == [("a", 3.0)]  # the most overdue first, one job per call
    assert hk.run_one()
    assert [n for n, _ in ran] == ["a", "b"]
    assert not hk.run_one()  # both rescheduled from now: nothing due, no burst of catch-up runs


def test_a_report_waits_for_a_tick_with_room_for_it_and_the_backstop_runs_it_when_none_has():
    hk, clock, ran = _scheduler({"slow": 0.001}, {"slow": 0.5})
    clock.t = 1.0
    assert hk.run_one()  # its cost is unknown (0) the first time: it runs and is measured (1 ms)
    clock.t = 2.0
    assert not hk.run_one(deadline=clock.t + 0.0005)  # due, but 1 ms does not fit in 0.5 ms of slack
    assert len(ran) == 1
    assert hk.run_one(deadline=clock.t + 0.002)  # the next tick with room runs it
    assert len(ran) == 2
    clock.t = 2.51 + hk.grace_s + 0.01  # overdue by more than the grace: no tick had room (or none came)
    hk.backstop()
    assert len(ran) == 3


def test_the_cost_estimate_forgets_one_slow_run():
    hk, clock, ran = _scheduler({"j": 0.002}, {"j": 0.01})
    clock.t = 1.0
    hk.run_one()
    job = hk.jobs[0]
    assert job[3] == pytest.approx(0.002)
    job[1] = lambda: None  # later runs are fast: the estimate decays towards them
    for _ in range(60):
        clock.t = job[2]
        hk.run_one()
    assert job[3] < 0.002 * Housekeeping.COST_DECAY ** 50


def test_latency_histogram_percentiles_match_numpy_within_a_bin_over_the_whole_run():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.exponential(8e-4, 20_000), [0.5]])  # one sample past the last bin
    h = LatencyHistogram(bin_s=1e-5, max_s=0.1)
    for v in x:
        h.add(float(v))
    for q, got in zip((50, 99, 99.9), h.percentiles(50, 99, 99.9)):
        assert abs(got - np.percentile(x, q)) <= 1e-5 + 1e-12
    assert h.max == 0.5 and h.n == x.size
    assert h.count_over(0.002) == int((x >= 0.002).sum())
    assert np.isnan(LatencyHistogram().percentile(99))


def test_rolling_keeps_the_last_n_and_its_percentiles_are_numpys():
    r = Rolling(100)
    assert len(r) == 0 and all(np.isnan(r.percentiles(50, 99)))
    for v in range(250):
        r.append(float(v))
    assert len(r) == 100
    kept = np.arange(150, 250, dtype=float)
    assert r.percentiles(50, 99) == pytest.approx([np.percentile(kept, 50), np.percentile(kept, 99)])


def test_event_trace_keeps_the_newest_events_in_order(tmp_path):
    tr = EventTrace(capacity=10)
    for k in range(25):
        tr.mark(SIM_PUB, k, t=float(k))
    path = tmp_path / "trace.npz"
    tr.save(str(path))
    z = np.load(path)
    assert z["key"].tolist() == list(range(15, 25))
    assert z["t"].tolist() == [float(k) for k in range(15, 25)]
    assert (z["code"] == SIM_PUB).all()


def test_a_stream_is_stale_at_two_checks_in_a_row_so_a_stall_of_the_process_is_not_a_silent_stream():
    """The checks of a 50 Hz watchdog (timeout 50 ms) on a stream of 500 Hz. After this process was held up for
    300 ms its first check runs before the samples that came meanwhile are taken: over the timeout once, then
    fresh; a stream that stopped stays over it and is stale at the next check."""
    timeout, period = 0.05, 0.02
    w = StaleWatch(timeout)
    assert not any(w.stale(age) for age in (0.0, 0.002, timeout))  # fresh, and at the timeout itself
    assert not w.stale(0.3)  # the first check after the stall: the samples are still in the queue
    assert not w.stale(0.001)  # they were taken before the next check: the stream is alive
    assert not w.stale(timeout + period)  # the stream stops: over the timeout at one check ...
    assert w.stale(timeout + 2 * period)  # ... and at the next: stale, one check period after the timeout
    assert w.stale(timeout + 3 * period)  # and stays so until a sample comes
    assert not w.stale(0.0)


def test_the_machine_reference_times_every_nth_tick():
    from bruce_experiments import machine

    ref = machine.Reference(every=3)
    for _ in range(30):
        ref.tick()
    r = ref.result()
    assert r["n"] == 10
    assert 0.0 < r["p50"] <= r["p99"] <= r["max"]
    assert "during the run" in machine.summary(r)
