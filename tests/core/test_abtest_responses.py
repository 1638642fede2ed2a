"""Answers are saved at once, a rater resumes where they stopped, and damaged files name the row."""
from __future__ import annotations

import pytest

from core.abtest import RaterSession, make_design, read_raters, read_responses, write_trials
from core.errors import BadInput


@pytest.fixture
def test_dir(tmp_path):
    d = make_design(["a", "b", "c"], ["s0", "s1"], seed=5)
    write_trials(d, tmp_path / "trials.csv")
    return tmp_path, d


def test_answer_saved_at_once_and_resume(test_dir):
    folder, d = test_dir
    s = RaterSession(folder, d, "ann")
    assert s.slot == 0 and s.done == 0 and s.total == len(d.trials)
    first = s.order[s.next_index()]
    s.answer(first.id, "left")
    # on disk before anything else happens
    rows = (folder / "responses.csv").read_text().splitlines()
    assert rows == ["rater,trial,choice", f"ann,{first.id},left"]
    second = s.order[s.next_index()]
    assert second.id != first.id
    s.answer(second.id, "none")
    again = RaterSession(folder, d, "ann")                    # stop and resume
    assert again.slot == 0 and again.done == 2
    assert again.order[again.next_index()].id == s.order[2].id
    bob = RaterSession(folder, d, " bob ")                     # a second rater, next slot
    assert bob.rater == "bob" and bob.slot == 1 and bob.done == 0
    assert [t.id for t in bob.order] != [t.id for t in s.order]
    assert read_raters(folder / "raters.csv") == {"ann": 0, "bob": 1}


def test_finished_after_every_trial(test_dir):
    folder, d = test_dir
    s = RaterSession(folder, d, "ann")
    while (i := s.next_index()) is not None:
        s.answer(s.order[i].id, "right")
    assert s.finished
    again = RaterSession(folder, d, "ann")
    assert again.finished and again.next_index() is None


def test_torn_last_row_is_kept_apart(test_dir):
    folder, d = test_dir
    s = RaterSession(folder, d, "ann")
    s.answer(d.trials[0].id, "left")
    with open(folder / "responses.csv", "a") as f:
        f.write("ann,t0")                                      # a crash mid-write
    s.answer(d.trials[1].id, "right")
    lines = (folder / "responses.csv").read_text().splitlines()
    assert lines[-2] == "ann,t0" and lines[-1] == f"ann,{d.trials[1].id},right"
    with pytest.raises(BadInput, match="row 3"):
        read_responses(folder / "responses.csv", d)


def test_bad_rater_names(test_dir):
    folder, d = test_dir
    for bad in ("", "   ", "a,b", 'x"y', "a\nb", "x" * 65):
        with pytest.raises(BadInput, match="rater name"):
            RaterSession(folder, d, bad)


@pytest.mark.parametrize("body,match", [
    ("rater,trial,choice\nann,t01,left\nann,t02,maybe\n", "row 3.*choice 'maybe'"),
    ("rater,trial,choice\nann,t99,left\n", "row 2.*unknown trial id 't99'"),
    ("rater,trial,choice\nzed,t01,left\n", "row 2.*unknown rater 'zed'"),
    ("rater,choice\nann,left\n", "row 1.*missing column.*trial"),
    ("rater,trial,choice\nann,t01\n", "row 2.*field"),
    ("rater,trial,choice\n,t01,left\n", "row 2.*empty rater"),
    ("rater,trial,choice\nann,t01,left\n\x00\x01\x02", "row 3.*binary"),
])
def test_damaged_responses_name_the_row(test_dir, body, match):
    folder, d = test_dir
    (folder / "responses.csv").write_text(body)
    with pytest.raises(BadInput, match=match):
        read_responses(folder / "responses.csv", d, {"ann": 0})


def test_not_utf8_names_the_row(test_dir):
    folder, d = test_dir
    (folder / "responses.csv").write_bytes(b"rater,trial,choice\nann,t01,left\nb\xff\xfe,t02,left\n")
    with pytest.raises(BadInput, match="row 3.*UTF-8"):
        read_responses(folder / "responses.csv", d, {"ann": 0})


def test_choice_case_and_spaces_are_forgiven(test_dir):
    folder, d = test_dir
    (folder / "responses.csv").write_text("rater,trial,choice\nann, t01 , Left\n")
    assert read_responses(folder / "responses.csv", d)[0].choice == "left"


def test_each_answer_is_fsynced_before_answer_returns(test_dir, monkeypatch):
    import core.abtest.responses as responses
    folder, d = test_dir
    s = RaterSession(folder, d, "ann")
    synced = []
    real = responses.os.fsync

    def fsync(fd):
        synced.append((folder / "responses.csv").read_text().count("\n"))
        real(fd)
    monkeypatch.setattr(responses.os, "fsync", fsync)
    s.answer(d.trials[0].id, "left")
    s.answer(d.trials[1].id, "right")
    # the file is synced once per answer (plus the folder when the file is new), each time
    # already holding that answer
    assert synced[0] == 2 and synced[-1] == 3
