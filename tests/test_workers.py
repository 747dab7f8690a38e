"""Workers held out of everything (``evaluation.heldout_subjects``): the ``new_workers`` clip split."""

from __future__ import annotations

import pandas as pd
import pytest

from ergorl.data.workers import NEW_WORKERS, HeldoutWorkers, choose_heldout, heldout_enabled, mark_new_workers
from ergorl.errors import ConfigError

TWELVE = [f"ErgoSynth_S{k:02d}" for k in range(1, 13)]


def test_auto_holds_out_a_seeded_quarter():
    chosen = choose_heldout(TWELVE, HeldoutWorkers(), seed=0)
    assert len(chosen) == 3 and set(chosen) < set(TWELVE) and list(chosen) == sorted(chosen)
    assert choose_heldout(reversed(TWELVE), HeldoutWorkers(), seed=0) == chosen  # the input order does not matter
    assert choose_heldout(TWELVE * 2, HeldoutWorkers(), seed=0) == chosen  # one id per worker, however many clips
    others = {choose_heldout(TWELVE, HeldoutWorkers(), seed=s) for s in range(1, 6)}
    assert any(o != chosen for o in others)  # another master seed, another draw
    assert len(choose_heldout(TWELVE[:3], HeldoutWorkers(), seed=0)) == 1  # 0.75 rounds to 1
    assert len(choose_heldout(TWELVE[:2], HeldoutWorkers(fraction=0.9), seed=0)) == 1  # never every worker
    assert len(choose_heldout(TWELVE, HeldoutWorkers(fraction=0.5), seed=0)) == 6


def test_explicit_lists_and_off():
    assert choose_heldout(TWELVE, HeldoutWorkers(("ErgoSynth_S05", "ErgoSynth_S02")), 0) == ("ErgoSynth_S02",
                                                                                            "ErgoSynth_S05")
    assert choose_heldout(TWELVE, HeldoutWorkers(()), 0) == ()
    for off in ([], None):
        settings = HeldoutWorkers.from_config({"heldout_subjects": off, "heldout_fraction": 0.25})
        assert not settings.enabled and choose_heldout(TWELVE, settings, 0) == ()
        assert not heldout_enabled({"heldout_subjects": off})
    assert heldout_enabled({"heldout_subjects": "auto"}) and heldout_enabled({"heldout_subjects": ["x"]})
    assert HeldoutWorkers.from_config({"heldout_subjects": ["a", "b"]}).subjects == ("a", "b")


def test_bad_choices_name_the_key():
    with pytest.raises(ConfigError, match=r"evaluation.heldout_subjects names \['nobody'\]"):
        choose_heldout(TWELVE, HeldoutWorkers(("nobody",)), 0)
    with pytest.raises(ConfigError, match="holds out every worker"):
        choose_heldout(TWELVE[:2], HeldoutWorkers(tuple(TWELVE[:2])), 0)
    with pytest.raises(ConfigError, match=r"heldout_subjects: \[\]"):
        choose_heldout(TWELVE[:1], HeldoutWorkers(), 0)
    with pytest.raises(ConfigError, match="neither 'auto'"):
        HeldoutWorkers("all")
    with pytest.raises(ConfigError, match="heldout_fraction"):
        HeldoutWorkers(fraction=1.0)


def test_new_workers_leave_train_and_val_but_keep_their_babel_split():
    index = pd.DataFrame({"clip_id": list("abcd"), "subject_id": ["S1", "S1", "S2", "S3"],
                          "split": ["train", "val", "train", "val"]})
    marked = mark_new_workers(index, ["S1"])
    assert list(marked.split) == [NEW_WORKERS, NEW_WORKERS, "train", "val"]
    assert list(marked.babel_split) == ["train", "val", "train", "val"]
    assert list(index.split) == ["train", "val", "train", "val"]  # the input is not changed
    assert list(mark_new_workers(index, []).split) == list(index.split)
