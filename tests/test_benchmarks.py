"""Benchmarks run in a small form so they cannot rot; full size is slow."""

import pytest

from benchmarks import exact_h2, lmi_time


def test_exact_h2_benchmark_small():
    rows = exact_h2.run(sizes=(4, 8), structured_only=(20,), repeat=1,
                        out=lambda *a: None)
    assert [r["M"] for r in rows] == [4, 8, 20]
    for r in rows[:2]:
        assert r["rel_diff"] < 1e-9 and r["full_s"] > 0


@pytest.mark.slow
def test_exact_h2_benchmark_full_size():
    rows = exact_h2.run(sizes=(50, 200), structured_only=(2000,), repeat=1)
    assert all(r.get("rel_diff", 0) < 1e-9 for r in rows)


def test_lmi_time_benchmark_small():
    rows = lmi_time.run(repeat=1, problems=("paper-homogeneous",),
                        methods=("certified",), out=lambda *a: None)
    assert rows[0]["method"] == "certified" and rows[0]["solves"] >= 1
    assert rows[0]["gamma"] <= 35


def test_descent_benchmark_small():
    from benchmarks import descent_time
    row = descent_time.run(repeat=1, out=lambda *a: None)
    assert row["ratio"] <= 1.01 and row["grad_s"] > 0
