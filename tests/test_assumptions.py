"""The assumption table is read from the configs' docstrings."""

from dataclasses import dataclass

import pytest

from sfdqn.assumptions import assumptions_of, field_docs
from sfdqn.config import ContactConfig, RewardConfig, ThresholdSelection


@dataclass(frozen=True)
class _Demo:
    """Demo.

    Attributes:
        a: From the paper, Sec. I.
        b: Assumption: 2, because
            reasons span lines.
    """

    a: int = 1
    b: int = 2


def test_field_docs_joins_continuation_lines():
    assert field_docs(_Demo) == {
        "a": "From the paper, Sec. I.",
        "b": "Assumption: 2, because reasons span lines.",
    }


def test_only_assumptions():
    rows = assumptions_of(_Demo)
    assert [(r.field, r.value) for r in rows] == [("b", "2")]
    assert len(assumptions_of(_Demo, only_assumptions=False)) == 2


def test_real_configs_document_every_field():
    for cls in (ContactConfig, RewardConfig, ThresholdSelection):
        docs = field_docs(cls)
        assert set(docs) == set(cls.__dataclass_fields__), cls
    names = {r.field for r in assumptions_of(ContactConfig, ThresholdSelection)}
    assert {"threshold", "max_false_rate", "exclusion_factor"} <= names


def test_not_a_dataclass():
    with pytest.raises(TypeError):
        assumptions_of(int)
