"""Hard-case matrix through the numpy reference."""

import importlib.util
import pathlib

import pytest

from hard_cases import CASES, evaluate_case


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_hard_case_reference(case):
    if case.error is not None:
        with pytest.raises(case.error) as err:
            evaluate_case(case)
        assert case.message in str(err.value)
        return
    case.check(evaluate_case(case))


def test_hard_cases_doc_is_current():
    """docs/hard-cases.md is generated from CASES (tools/hard_cases_doc.py)."""
    root = pathlib.Path(__file__).resolve().parents[2]
    spec = importlib.util.spec_from_file_location("hard_cases_doc", root / "tools" / "hard_cases_doc.py")
    doc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(doc)
    assert all(c.notes for c in CASES), "every case says its right answer in notes"
    assert doc.DOC.read_text(encoding="utf-8") == doc.render(CASES), \
        "docs/hard-cases.md is out of date: run tools/hard_cases_doc.py"
