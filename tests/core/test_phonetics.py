"""Phone inventory, attributes, alphabet conversion, silences and tree questions (core.phonetics)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.errors import BadInput
from core.model import Interval
from core.phonetics import (ATTRIBUTES, Inventory, Question, answer_matrix, convert_intervals,
                            convert_intervals_report, guess_alphabet, merge_silences,
                            normalise_silence, priority_key, question_set, to_xsampa)
from core.phonetics.inventory import PHONES_DIR, load_json

INV = Inventory.default()


def true_attrs(label: str) -> set[str]:
    return {k for k, v in INV.attributes(label).items() if v}


# ------------------------------------------------------------------ inventory and attributes

def test_stored_table_equals_panphon_plus_overrides():
    from core.phonetics.build import build_table
    stored = json.loads((PHONES_DIR / "inventory.json").read_text(encoding="utf-8"))
    assert build_table() == stored


def test_loading_the_table_gives_the_inventory():
    inv = Inventory.from_table(load_json("inventory.json"))
    assert inv.phones == INV.phones


def test_attribute_names_follow_method():
    assert ATTRIBUTES[:3] == ("vowel", "consonant", "silence")
    assert len(ATTRIBUTES) == 29 and len(set(ATTRIBUTES)) == 29
    for a in ("bilabial", "labiodental", "dental", "alveolar", "postalveolar", "palatal", "velar",
              "glottal", "stop", "nasal", "fricative", "affricate", "approximant", "lateral",
              "voiced", "high", "mid", "low", "front", "central", "back", "rounded", "diphthong",
              "long", "schwa", "rhotic"):
        assert a in ATTRIBUTES


@pytest.mark.parametrize("label, expected", [
    ("p", {"consonant", "bilabial", "stop"}),
    ("b", {"consonant", "bilabial", "stop", "voiced"}),
    ("m", {"consonant", "bilabial", "nasal", "voiced"}),
    ("f", {"consonant", "labiodental", "fricative"}),
    ("T", {"consonant", "dental", "fricative"}),
    ("s", {"consonant", "alveolar", "fricative"}),
    ("S", {"consonant", "postalveolar", "fricative"}),
    ("tS", {"consonant", "postalveolar", "affricate"}),
    ("dZ", {"consonant", "postalveolar", "affricate", "voiced"}),
    ("k", {"consonant", "velar", "stop"}),
    ("N", {"consonant", "velar", "nasal", "voiced"}),
    ("h", {"consonant", "glottal", "fricative"}),
    ("?", {"consonant", "glottal", "stop"}),
    ("j", {"consonant", "palatal", "approximant", "voiced"}),
    ("w", {"consonant", "bilabial", "velar", "approximant", "voiced", "rounded"}),
    ("l", {"consonant", "alveolar", "lateral", "voiced"}),
    ("r\\", {"consonant", "alveolar", "approximant", "voiced", "rounded", "rhotic"}),
    ("u:", {"vowel", "voiced", "high", "back", "rounded", "long"}),
    ("i:", {"vowel", "voiced", "high", "front", "long"}),
    ("I", {"vowel", "voiced", "high", "front"}),
    ("{", {"vowel", "voiced", "low", "front"}),
    ("A:", {"vowel", "voiced", "low", "back", "long"}),
    ("V", {"vowel", "voiced", "mid", "back"}),
    ("@", {"vowel", "voiced", "mid", "central", "schwa"}),
    ("@`", {"vowel", "voiced", "mid", "central", "schwa", "rhotic"}),
    ("3`", {"vowel", "voiced", "mid", "central", "rhotic"}),
    ("aI", {"vowel", "voiced", "low", "central", "diphthong"}),
    ("oU", {"vowel", "voiced", "mid", "back", "rounded", "diphthong"}),
    ("OI", {"vowel", "voiced", "mid", "back", "rounded", "diphthong"}),
    ("sil", {"silence"}),
])
def test_attributes(label, expected):
    assert true_attrs(label) == expected


def test_vector_order_and_helpers():
    v = INV.vector("p")
    assert v.dtype == bool and v.shape == (len(ATTRIBUTES),)
    assert [ATTRIBUTES[i] for i in np.flatnonzero(v)] == ["consonant", "bilabial", "stop"]
    assert INV.is_vowel("aI") and not INV.is_vowel("tS") and INV.is_silence("sil")
    assert INV.with_attribute("labiodental") == ["f", "v"]
    assert INV.with_attribute("affricate") == ["tS", "dZ"]
    with pytest.raises(BadInput) as e:
        INV.vector("rr")
    assert "'rr'" in e.value.message and e.value.hint == "nearest known label: 'r\\\\'"


def test_every_phone_is_exactly_one_of_vowel_consonant_silence():
    m = INV.matrix[:, :3].sum(axis=1)
    assert (m == 1).all()
    vowels = INV.matrix[:, 0]
    hmid = INV.matrix[vowels][:, [ATTRIBUTES.index(a) for a in ("high", "mid", "low")]]
    assert (hmid.sum(axis=1) == 1).all()       # every vowel has exactly one height
    fcb = INV.matrix[vowels][:, [ATTRIBUTES.index(a) for a in ("front", "central", "back")]]
    assert (fcb.sum(axis=1) == 1).all()        # and exactly one backness


def test_inventory_covers_vtl_corpus(vtl_dir):
    meta = json.loads((vtl_dir / "corpus.json").read_text())
    missing = [p for p in meta["xsampa_inventory"] if not INV.is_known(p)]
    assert missing == []


def test_inventory_covers_grid_table(grid_dir):
    table = json.loads((grid_dir / "corpus.json").read_text())["alignment"]["arpabet_to_xsampa"]
    assert [x for x in table.values() if not INV.is_known(x)] == []
    assert {a: to_xsampa(a, "arpabet") for a in table} == table     # our ARPAbet table agrees


def test_inventory_has_the_usual_english_set():
    english = ("p b t d k g f v T D s z S Z h tS dZ m n N l r\\ w j "
               "i: I E { A: Q O: U u: V @ 3: eI aI OI aU @U oU I@ e@ U@ 3` @` sil").split()
    assert [p for p in english if not INV.is_known(p)] == []


def test_nearest():
    assert INV.nearest("p") == "p"
    assert INV.nearest("r") == "r\\"
    assert INV.nearest("4") == "t"
    assert INV.nearest("SIL") == "sil"
    assert INV.nearest("tSh") == "tS"
    assert INV.nearest("qqqqq") is None


def test_every_table_target_is_in_the_inventory():
    targets = list(load_json("xsampa.json")["aliases"].values())
    a = load_json("arpabet.json")
    targets += [*a["phones"].values(), *a["stressed"].values(), *a["extensions"].values()]
    targets += list(load_json("ipa.json")["labels"].values())
    for name in ("sampa", "mocha"):
        t = load_json(f"{name}.json")
        targets += list(t["labels"].values()) + list(t.get("attach_next", {}).values())
        targets += [p for pair in t.get("split", {}).values() for p in pair]
    assert sorted({x for x in targets if not INV.is_known(x)}) == []
    assert len(load_json("arpabet.json")["phones"]) == 39


# ------------------------------------------------------------------ alphabets

@pytest.mark.parametrize("label, expected", [
    ("AY1", "aI"), ("ay1", "aI"), ("AY", "aI"), ("AH0", "@"), ("AH1", "V"), ("AH2", "V"),
    ("AH", "V"), ("ER0", "@`"), ("ER1", "3`"), ("ER2", "3`"), ("ER", "3`"), ("IY0", "i:"),
    ("CH", "tS"), ("JH", "dZ"), ("DH", "D"), ("HH", "h"), ("NG", "N"), ("R", "r\\"), ("Y", "j"),
    ("sp", "sil"), ("SIL", "sil"), ("", "sil"), ("AX", "@"), ("DX", "t"),
])
def test_arpabet(label, expected):
    assert to_xsampa(label, "arpabet") == expected


def test_haskins_arpabet_labels(realdata):
    scipy_io = pytest.importorskip("scipy.io")
    m = scipy_io.loadmat(str(realdata / "haskins_ieee_examples" / "F01_B01_S01_R01_N.mat"),
                         squeeze_me=True, struct_as_record=False)
    audio = next(v for k, v in m.items() if not k.startswith("_"))[0]
    xs = [to_xsampa(p.LABEL, "arpabet") for p in audio.PHONES]
    assert " ".join(xs) == ("sil D @ b 3` tS k @ n u: s l I d A: n D @ s m u: D p l { N k s sil")


@pytest.mark.parametrize("label, expected", [
    ("tʃ", "tS"), ("t͡ʃ", "tS"), ("dʒ", "dZ"), ("ɹ", "r\\"), ("r", "r\\"), ("aɪ", "aI"),
    ("aj", "aI"), ("oʊ", "oU"), ("ow", "oU"), ("ej", "eI"), ("aw", "aU"), ("ɔj", "OI"),
    ("ə", "@"), ("iː", "i:"), ("ɑː", "A:"), ("ɔː", "O:"), ("uː", "u:"), ("ɜː", "3:"),
    ("ɾ", "t"), ("tʲ", "t"), ("tʰ", "t"), ("ɫ", "l"), ("ɫ̩", "l"), ("m̩", "m"), ("ɚ", "@`"),
    ("ɝ", "3`"), ("ʔ", "?"), ("æ", "{"), ("θ", "T"), ("ð", "D"), ("ŋ", "N"), ("ʃ", "S"),
    ("ʒ", "Z"), ("ɡ", "g"), ("ɪ", "I"), ("ʊ", "U"), ("ɛ", "E"), ("ʌ", "V"), ("ɒ", "Q"),
    ("cʰ", "k"), ("ɟ", "g"), ("ç", "C"), ("ɐ", "6"), ("ʉː", "u:"), ("əʊ", "@U"), ("ɪə", "I@"),
    ("œ", "9"),
])
def test_ipa(label, expected):
    assert to_xsampa(label, "ipa") == expected


def test_mfa_english_phone_set_converts():
    mfa = ("aj aw b bʲ c cʰ cʷ d dʒ dʲ ej f fʲ h i iː j k kʰ kʷ l m mʲ m̩ n n̩ ow p pʰ pʲ pʷ s t "
           "tʃ tʰ tʲ tʷ v vʲ w z æ ç ð ŋ ɐ ɑ ɑː ɒ ɒː ɔj ə ɚ ɛ ɛː ɜː ɝ ɟ ɟʷ ɡ ɡʷ ɪ ɫ ɫ̩ ɱ ɲ ɹ ɾ ʃ "
           "ʉ ʉː ʊ ʎ ʒ ʔ θ t̪ d̪").split()
    assert all(INV.is_known(to_xsampa(p, "ipa")) for p in mfa)


@pytest.mark.parametrize("label, expected", [
    ("@:", "3:"), ("ei", "eI"), ("ai", "aI"), ("oi", "OI"), ("@u", "@U"), ("I@", "I@"),
    ("e@", "e@"), ("H", "h"), ("V", "V"), ("E", "E"), ("O", "Q"), ("Q", "Q"), ("o:", "O:"),
    ("A", "{"), ("r", "r\\"), ("j", "j"), ("tS", "tS"), ("dZ", "dZ"), ("H#", "sil"),
])
def test_sampa(label, expected):
    assert to_xsampa(label, "sampa") == expected


def test_sampa_rules_attach_and_split():
    raw = [(0.0, 0.1, ""), (0.1, 0.2, "t"), (0.2, 0.25, "H"), (0.25, 0.4, "@:"),
           (0.4, 0.45, "On"), (0.45, 0.5, "n"), (0.5, 0.7, "db"), (0.7, 0.8, "sil"),
           (0.8, 0.9, "H"), (0.9, 1.0, "#")]
    out = convert_intervals(raw, "sampa")
    assert [(round(p.start, 3), round(p.end, 3), p.label) for p in out] == [
        (0.0, 0.1, "sil"), (0.1, 0.25, "t"), (0.25, 0.4, "3:"), (0.4, 0.5, "n"),
        (0.5, 0.6, "d"), (0.6, 0.7, "b"), (0.7, 0.8, "sil"), (0.8, 0.9, "h"), (0.9, 1.0, "sil")]
    with pytest.raises(BadInput, match=r"'db' is two phones \(d \+ b\)"):
        to_xsampa("db", "sampa")


def test_mocha_lab_labels(realdata):
    lab = (realdata / "mocha_timit_fsew0_001" / "fsew0_001.lab").read_text().split("\n")
    raw = [(float(a), float(b), c) for a, b, c in (line.split() for line in lab if line.strip())]
    out = convert_intervals(raw, "mocha")
    assert " ".join(p.label for p in out) == "sil D I s w @ z i: z i f @ r\\ V s sil"
    assert (out[0].start, out[0].end) == (0.0, 0.35)    # sil + breath + sil merged


def test_xsampa_aliases_and_identity():
    assert to_xsampa("aI") == "aI"
    assert to_xsampa("r", "xsampa") == "r\\"
    assert to_xsampa("4") == "t"
    assert to_xsampa("_") == "sil"


def test_unknown_label_names_it_and_suggests():
    with pytest.raises(BadInput) as e:
        to_xsampa("PT", "arpabet")
    assert e.value.message == "unknown ARPAbet phone label 'PT'"
    assert e.value.hint == "nearest known label: 'P'"
    with pytest.raises(BadInput) as e:
        to_xsampa("tSS", "xsampa")
    assert e.value.message == "unknown X-SAMPA phone label 'tSS'" and "'tS'" in e.value.hint
    with pytest.raises(BadInput, match="unknown alphabet 'klingon'"):
        to_xsampa("p", "klingon")


def test_convert_intervals_reports_every_unknown_with_time():
    raw = [(0.0, 0.1, "sil"), (0.1, 0.2, "PT"), (0.2, 0.3, "AA1"), (0.3, 0.4, "QQ")]
    out, issues = convert_intervals_report(raw, "arpabet")
    assert [p.label for p in out] == ["sil", "PT", "A:", "QQ"]
    assert [(i.label, i.start) for i in issues] == [("PT", 0.1), ("QQ", 0.3)]
    with pytest.raises(BadInput) as e:
        convert_intervals(raw, "arpabet")
    assert e.value.message.startswith("2 unknown ARPAbet phone labels: 'PT' at 0.100 s "
                                      "(nearest known label: 'P'); 'QQ' at 0.300 s")


# ------------------------------------------------------------------ silences

@pytest.mark.parametrize("label", ["", "  ", "sp", "_", "#", "<p:>", "pau", "SIL", "sil", "h#",
                                   "H#", "SP"])
def test_silence_labels(label):
    assert normalise_silence(label) == "sil"


@pytest.mark.parametrize("label", ["spn", "breath", "p", "S", "sh", "silly"])
def test_not_silence(label):
    assert normalise_silence(label) == label


def test_merge_silences():
    ivs = [Interval(0, 1, "sil"), Interval(1, 2, "sp"), Interval(2, 2.5, ""), Interval(2.5, 3, "p"),
           Interval(3, 4, "sil"), Interval(4, 5, "pau"), Interval(5.5, 6, "sil")]
    out = merge_silences(ivs)
    assert [(p.start, p.end, p.label) for p in out] == [
        (0, 2.5, "sil"), (2.5, 3, "p"), (3, 5, "sil"), (5.5, 6, "sil")]   # a gap keeps runs apart
    assert ivs[0].end == 1                                                   # input untouched


def test_guess_alphabet():
    assert guess_alphabet(["", "B", "AA1", "R", "IY0"]) == "arpabet"
    assert guess_alphabet(["sp", "DH", "AH0"]) == "arpabet"
    assert guess_alphabet(["m", "ə", "ɹ"]) == "ipa"
    assert guess_alphabet(["sil", "p", "aI", "tS"]) == "xsampa"
    assert guess_alphabet(["sil", "I", "V", "D"]) == "xsampa"


# ------------------------------------------------------------------ questions

def test_question_set_count_and_content():
    qs = question_set()
    n_phones = len(INV) - 1                            # no identity question for sil
    assert len(qs) == 3 * (len(ATTRIBUTES) + n_phones) == 282
    assert len(set(qs)) == len(qs)
    assert sum(q.kind == "attr" for q in qs) == 87
    assert Question("C", "phone", "sil") not in qs
    assert Question("L", "attr", "vowel").text == "L is vowel"
    assert Question("R", "phone", "p").text == "R is 'p'"
    assert Question("C", "attr", "rounded").description == "Is the centre phone rounded?"
    with pytest.raises(BadInput):
        Question("C", "attr", "sparkly")
    with pytest.raises(BadInput):
        Question("X", "attr", "vowel")


def test_answer_matrix_values():
    tri = [("sil", "p", "u:"), ("aI", "tS", "@"), ("m", "aI", "sil")]
    qs = [Question("C", "attr", "bilabial"), Question("R", "attr", "rounded"),
          Question("L", "attr", "silence"), Question("C", "phone", "p"),
          Question("L", "attr", "diphthong"), Question("C", "attr", "affricate"),
          Question("R", "attr", "schwa"), Question("C", "attr", "vowel"),
          Question("L", "phone", "m")]
    a = answer_matrix(tri, qs)
    assert a.dtype == bool and a.shape == (3, 9)
    assert a.tolist() == [
        [True, True, True, True, False, False, False, False, False],
        [False, False, False, False, True, True, True, False, False],
        [False, False, False, False, False, False, False, True, True]]


def test_answer_matrix_matches_brute_force():
    rng = np.random.default_rng(1)
    tri = [tuple(INV.phones[i] for i in row) for row in rng.integers(0, len(INV), (300, 3))]
    qs = question_set()
    a = answer_matrix(tri, qs)
    pos = {"L": 0, "C": 1, "R": 2}
    for n in range(0, 300, 7):
        for j, q in enumerate(qs):
            lab = tri[n][pos[q.position]]
            want = INV.attributes(lab)[q.name] if q.kind == "attr" else lab == q.name
            assert a[n, j] == want


def test_answer_matrix_shape_on_many_triphones():
    """100k random triphones answer all 282 questions (its speed is benchmarked, not asserted)."""
    rng = np.random.default_rng(0)
    tri = [tuple(INV.phones[i] for i in row) for row in rng.integers(0, len(INV), (100_000, 3))]
    a = answer_matrix(tri, question_set())
    assert a.shape == (100_000, 282)


def test_answer_matrix_unknown_label():
    with pytest.raises(BadInput) as e:
        answer_matrix([("sil", "rr", "p")], question_set())
    assert "'rr'" in e.value.message and "r\\\\" in e.value.hint


def test_priority_key():
    qs = sorted(question_set(), key=priority_key)
    assert [q.text for q in qs[:4]] == ["C is vowel", "L is vowel", "R is vowel", "C is consonant"]
    kinds = [q.kind for q in qs]
    assert kinds.index("phone") == 87 and "attr" not in kinds[87:]        # identity after attributes
    order = load_json("question_priority.json")["attributes"]
    assert sorted(order) == sorted(ATTRIBUTES)
    assert order.index("bilabial") < order.index("voiced")
    assert priority_key(Question("C", "phone", "p")) < priority_key(Question("L", "phone", "p"))
    assert priority_key(Question("R", "attr", "rounded")) < priority_key(Question("C", "attr", "voiced"))
