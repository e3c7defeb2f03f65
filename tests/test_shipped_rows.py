"""Every shipped benchmark table re-runs: a sample of its rows (one per controller, the cheapest
runs) made again from the table's recorded configuration must equal the shipped CSV exactly.
A change of numerics therefore cannot leave a table stale: regenerate the table with the
command its results.json / docs give, at the commit that changes the numbers."""

import os

import pytest

from training.shipped import check_table, shipped_tables, table_kind

TABLES = shipped_tables()


def test_there_are_shipped_tables():
    assert TABLES, "no shipped table found under models/*/benchmark or models/*/rop_benchmark"


@pytest.mark.parametrize("path", TABLES, ids=[os.path.relpath(p) for p in TABLES])
def test_shipped_rows_rerun_equal(path):
    diffs = check_table(path, per_controller=1)
    assert not diffs, "stale shipped table (regenerate it):\n" + "\n".join(diffs)


def test_a_changed_row_is_found():
    """The check itself can fail: a statistic one ulp away from the re-run is reported."""
    import math

    from training.shipped import differences, load_table, rerun_evaluate, sample_rows

    src = next((p for p in TABLES if table_kind(p) == "evaluate"), None)
    if src is None:
        pytest.skip("no evaluate-format table shipped")
    config, rows = load_table(src)
    row = dict(sample_rows("evaluate", config, rows)[0])
    new = rerun_evaluate(config, row)
    assert not differences("evaluate", row, new)
    row["stick_slip_severity"] = repr(math.nextafter(float(row["stick_slip_severity"]), math.inf))
    assert any("stick_slip_severity" in d for d in differences("evaluate", row, new))
