"""The RTO terminations figure: outcome labels and shares, the clipped L5/S1 axis, the PNG."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest

from ergorl.report.rto_terminations import (
    category_label,
    clipped_range,
    niosh_limits,
    outcome_label,
    outcome_shares,
    plot_rto_terminations,
    write_rto_terminations,
)


def episodes(n_per_category: int = 6, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    categories = np.repeat(["stoop_bend", "crouch", "turning_locomotion"], n_per_category)
    reasons = rng.choice(["none", "fall", "com_outside_support", "lumbar_overload"], len(categories))
    peaks = rng.uniform(1000, 6000, len(categories))
    peaks[0] = 250_000.0  # a physics spike
    return pd.DataFrame({"category": categories, "termination_reason": reasons, "success": reasons == "none",
                         "peak_l5s1_n": peaks})


def test_outcome_labels_read_success_and_words():
    assert outcome_label("none") == "success"
    assert outcome_label("com_outside_support") == "COM outside support"
    assert outcome_label("lumbar_overload") == "L5/S1 overload"
    assert outcome_label("some_new_reason") == "some new reason"
    assert category_label("stoop_bend") == "stoop / bend"
    assert category_label("turning_locomotion") == "turning locomotion"


def test_outcome_shares_per_category_success_first():
    table = pd.DataFrame({"category": ["a", "a", "a", "a", "b"],
                          "termination_reason": ["fall", "none", "fall", None, "none"]})
    shares = outcome_shares(table)
    assert list(shares.columns) == ["success", "fall"]  # success first, then the checking order
    assert shares.loc["a"].tolist() == [0.5, 0.5]  # a missing reason counts as no termination
    assert shares.loc["b"].tolist() == [1.0, 0.0]


def test_clipped_range_counts_values_beyond_the_percentile():
    values = np.r_[np.arange(1, 101) * 10.0, 50_000.0, np.nan]  # 10 ... 1000, one outlier, a NaN
    cut = clipped_range(values, percentile=99.0)
    assert cut.upper == pytest.approx(1000.0) and cut.n_beyond == 1 and cut.max_value == 50_000.0 and cut.rule == "p99"
    widened = clipped_range(values, 99.0, keep_visible=(3400.0, 6400.0), margin=1.05)
    assert widened.upper == pytest.approx(6720.0) and widened.n_beyond == 1  # both limit lines stay on the axis
    assert clipped_range(values, 99.0, keep_visible=(60_000.0,)).n_beyond == 0
    spikes = np.r_[np.linspace(1000.0, 5000.0, 30), [1e5] * 6]  # 17 % outliers: p99 is one of them
    fenced = clipped_range(spikes, 99.0)
    q1, q3 = 1000 + 8.75 * 4000 / 29, 1000 + 26.25 * 4000 / 29
    assert fenced.upper == pytest.approx(q3 + 3 * (q3 - q1)) and fenced.n_beyond == 6 and fenced.rule == "Q3 + 3 IQR"
    empty = clipped_range(np.array([np.nan]), keep_visible=(6400.0,), margin=1.0)
    assert empty.upper == 6400.0 and empty.n_beyond == 0


def test_niosh_limits_from_config():
    assert niosh_limits(None) == (3400.0, 6400.0)
    assert niosh_limits({"lumbar_action_limit_n": 3000, "lumbar_limit_n": 6000.0}) == (3000.0, 6000.0)


def test_figure_is_a_png_of_the_expected_size(tmp_path):
    path = plot_rto_terminations(episodes(), tmp_path / "figures" / "rto.png", 3400.0, 6400.0)
    image = mpimg.imread(path)
    assert image.shape[:2] == (572, 1430)  # 13 x 5.2 in at 110 dpi
    assert image[..., :3].std() > 0.05  # something drawn
    rollouts = tmp_path / "rollouts.parquet"
    episodes(seed=1).to_parquet(rollouts)
    written = write_rto_terminations(rollouts, tmp_path / "w.png", {"lumbar_limit_n": 6400})
    assert mpimg.imread(written).shape[:2] == (572, 1430)
