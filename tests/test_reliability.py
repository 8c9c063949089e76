"""Every row of the bad-input and fault table (tests/reliability/) gets its exit status and words,
without a traceback; docs/reliability.md is the table as generated."""

from __future__ import annotations

from pathlib import Path

import pytest

from reliability import all_cases, render, run_case

ROWS = all_cases()
PAGE = Path(__file__).resolve().parent.parent / "docs" / "reliability.md"


@pytest.mark.parametrize("area,case", ROWS, ids=[f"{a}-{c.id}" for a, c in ROWS])
def test_row(area, case, tmp_path):
    code, output = run_case(case, tmp_path)
    assert code == case.exit, f"exit {code}, expected {case.exit}:\n{output}"
    missing = [w for w in case.words if w not in output]
    assert not missing, f"missing {missing} in:\n{output}"
    assert "Traceback" not in output, output
    assert "np.float64(" not in output, output
    if case.check is not None:
        case.check(tmp_path, output)


def test_page_is_the_table():
    assert PAGE.read_text() == render(), "docs/reliability.md is stale: run `python tests/reliability --write`"
