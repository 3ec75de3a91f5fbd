from eval import timer as timer_module


def test_a_stage_inside_another_counts_as_its_own(monkeypatch):
    clock = iter([0.0, 1.0, 3.0, 4.0, 10.0, 10.5])  # plan opens, ik 1-3, ik 4-10, plan shuts
    monkeypatch.setattr(timer_module.time, "perf_counter", lambda: next(clock))
    timer = timer_module.Timer()
    with timer.stage("plan"):
        for _ in range(2):
            with timer.stage("ik"):
                pass
    assert dict(timer.seconds) == {"ik": 8.0, "plan": 2.5}
