"""Hard-case matrix through the numpy reference."""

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
