"""Category selection and segmentation into fixed-length windows."""

from __future__ import annotations

import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from ergorl.data.babel import BabelLabel
from ergorl.data.selection import LabelMatcher, categories_from_config, frame_mask, select_windows

CATEGORIES = categories_from_config(yaml.safe_load(open("config/config.yaml"))["selection"]["categories"])


def lab(act_cat, proc, start, end, raw=""):
    return BabelLabel(tuple(act_cat), proc, raw or proc, float(start), float(end))


def windows(labels, n_frames=600, stride=60, min_coverage=0.5):
    return select_windows(tuple(labels), CATEGORIES, n_frames, 30.0, 240, stride, min_coverage)


def test_each_category_is_selected():
    cases = {
        "stoop_bend": [lab(["bend"], "bend over", 0, 20)],
        "crouch": [lab(["squat", "crouch"], "squat down", 0, 20)],
        "reach": [lab(["arm movements", "touch object"], "reach forward", 0, 20)],
        "overhead": [lab(["raising body part"], "work overhead", 0, 20)],
        "turning_locomotion": [lab(["walk"], "walk", 0, 9), lab(["turn"], "turn left", 9, 11), lab(["walk"], "walk", 11, 20)],
    }
    for category, labels in cases.items():
        got = windows(labels)
        assert got and {w.category for w in got} == {category}, category


def test_reach_comes_from_label_text_not_act_cat():
    # BABEL has no 'reach' act_cat: the same act_cat without 'reach' in the text is not a reach
    assert not windows([lab(["arm movements"], "move arms", 0, 20)])
    assert windows([lab(["arm movements"], "arm", 0, 20, raw="reaching for a shelf")])[0].category == "reach"


def test_distractors_are_not_selected():
    for labels in ([lab(["sit"], "sit down", 0, 20)], [lab(["jump"], "jump", 0, 20)],
                   [lab(["wave", "hand movements"], "wave", 0, 20)], [lab(["stand"], "stand", 0, 20)]):
        assert windows(labels) == []


def test_walking_without_turn_is_not_turning_locomotion():
    assert windows([lab(["walk"], "walk", 0, 20)]) == []
    got = windows([lab(["walk"], "walk", 0, 20), lab(["turn"], "turn", 14, 15)])
    assert got and all(w.start_frame + 240 > 14 * 30 for w in got)


def test_windows_are_full_length_and_strided():
    got = windows([lab(["bend"], "bend over", 0, 20)], n_frames=600, stride=60)
    assert [w.start_frame for w in got] == [0, 60, 120, 180, 240, 300, 360]
    assert all(w.coverage == 1.0 for w in got)


def test_too_short_runs_give_no_window():
    assert windows([lab(["bend"], "bend over", 0, 3)], n_frames=600) == []
    assert windows([lab(["bend"], "bend over", 0, 20)], n_frames=200) == []  # sequence shorter than a clip


def test_coverage_threshold_and_best_category():
    labels = [lab(["bend"], "bend over", 0, 5), lab(["squat"], "squat down", 5, 8)]
    got = windows(labels, n_frames=240, min_coverage=0.5)
    assert [(w.category, round(w.coverage, 3)) for w in got] == [("stoop_bend", 0.625)]
    assert windows(labels, n_frames=240, min_coverage=0.7) == []


def test_frame_mask_follows_babel_convention():
    mask = frame_mask((lab(["bend"], "bend", 1.0, 2.0),), LabelMatcher(frozenset({"bend"})), 90, 30.0)
    assert mask[30] and mask[59] and not mask[29] and not mask[60]


@settings(max_examples=50, deadline=None)
@given(n_frames=st.integers(0, 1500), stride=st.integers(1, 300), start=st.floats(0, 40), length=st.floats(0, 40))
def test_windows_stay_inside_sequence(n_frames, stride, start, length):
    got = windows([lab(["bend"], "bend over", start, start + length)], n_frames=n_frames, stride=stride)
    for w in got:
        assert 0 <= w.start_frame and w.start_frame + 240 <= n_frames
        assert w.start_frame % stride == 0 and w.coverage >= 0.5
    assert len({w.start_frame for w in got}) == len(got)
