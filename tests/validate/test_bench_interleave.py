"""The bench's interleaved timing (``ratios.csv``): the callables run in
turn, the order reversed every other round, and each round's time is the
clock's difference around that call alone."""

from __future__ import annotations

import pytest

from nurbsray.benchmarks.suite import interleaved


def test_calls_alternate_and_each_time_is_its_own_call() -> None:
    log = []
    now = [0.0]

    def clock() -> float:
        return now[0]

    def work(name: str, cost: float):
        def f() -> None:
            log.append(name)
            now[0] += cost

        return f

    # A costs 1 s, B 3 s on a fake clock: any mix-up of the order, or of
    # which call a time belongs to, changes the lists below exactly
    times = interleaved([work("A", 1.0), work("B", 3.0)], 4, clock=clock)
    assert log == ["A", "B", "B", "A"] * 2
    assert times == [[1.0] * 4, [3.0] * 4]


def test_rounds_must_be_positive() -> None:
    with pytest.raises(ValueError, match="rounds"):
        interleaved([lambda: None], 0)
