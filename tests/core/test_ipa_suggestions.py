"""IPA labels where X-SAMPA is expected get their X-SAMPA spelling as the hint, not a random
one-letter phone; IPA tiers convert them."""
from __future__ import annotations

import pytest

from core.errors import BadInput
from core.phonetics import to_xsampa
from core.phonetics.alphabets import suggest
from core.textgrid_io import validate_alignment
from core.model import Alignment, Interval

IPA = {"ɑ": "A", "ɹ": "r\\", "ɒ": "Q", "ɫ": "l", "ɑː": "A:", "tʃ": "tS"}


@pytest.mark.parametrize("ipa, xsampa", IPA.items())
def test_ipa_labels_convert_and_are_suggested_in_xsampa(ipa, xsampa):
    assert to_xsampa(ipa, "ipa") == xsampa
    assert suggest(ipa, "xsampa") == xsampa
    with pytest.raises(BadInput) as e:
        to_xsampa(ipa, "xsampa")
    msg = str(e.value)
    assert f"in X-SAMPA it is {xsampa!r}" in msg and "--alphabet ipa" in msg
    assert "'p'" not in msg


def test_no_suggestion_that_shares_nothing_with_the_label():
    assert suggest("Ã", "xsampa") is None
    assert suggest("aa", "xsampa") == "a"


def test_validation_of_an_xsampa_tier_holding_ipa_names_the_spelling():
    al = Alignment(phones=[Interval(0.0, 0.2, "ɑ"), Interval(0.2, 0.4, "ɹ")], words=[],
                   xmin=0.0, xmax=0.4)
    text = " ".join(p.message for p in validate_alignment(al))
    assert "'A'" in text and "'r\\\\'" in text and "'p'" not in text
