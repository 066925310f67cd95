"""``sls-study substeps``: LayerScan-v0's beam split into longer or shorter substeps, each
against a finer one, and the bound that its speed puts on PPO's."""

import numpy as np
import pytest

from sls_env.accuracy import beam_substeps
from sls_env.cli import study
from sls_env.tasks.layer_scan import LAYER_SUBSTEP_TRAVEL_M

pytestmark = pytest.mark.xdist_group("beam_substeps")
"""One worker for these tests: they share kernel signatures that compile for seconds each,
which two workers starting them at once on an empty cache would both compile."""


def test_the_deviation_from_a_finer_split_shrinks_as_the_substeps_do():
    result = beam_substeps.run_study("easy", seeds=(0,), travels_m=(200e-6, 60e-6, LAYER_SUBSTEP_TRAVEL_M),
                                     vector_steps=0)
    reference, *splits = result.splits
    assert reference.reference and reference.substeps == 27
    assert reference.deviation_k == [0.0, 0.0]
    coarse, middle, fine = splits
    assert [split.substeps for split in splits] == [1, 4, 7]
    # a beam held still over longer stretches rounds each particle's dwell under it more
    # coarsely: the deviation grows with the travel per substep, episode by episode
    for k in range(2):
        assert fine.deviation_k[k] < middle.deviation_k[k] < coarse.deviation_k[k]
    # the same power sequence delivers the same energy, up to the substeps that straddle
    # the end of the path
    assert max(abs(e) for split in splits for e in split.energy) < 0.02
    assert result.bound_on_row_f(fine) is None  # no PPO baseline was timed


def test_the_bound_on_row_f_is_the_vector_env_rate_over_the_ppo_baseline():
    split = beam_substeps.SplitResult(30e-6, 7, vector_step_s=[2e-3, 1e-3, 4e-3])
    result = beam_substeps.SubstepStudy("easy", (0,), [split], pendulum_ppo_steps_per_s=[4000.0, 5000.0, 6000.0])
    assert result.bound_on_row_f(split) == pytest.approx((1 / 2e-3) / 5000.0)


def test_a_travel_that_is_not_a_positive_distance_is_refused_by_name():
    with pytest.raises(ValueError, match=r"travel_m must be a positive distance in m, got 0\.0"):
        beam_substeps.layer_scan_task(0.0)
    with pytest.raises(ValueError, match="travel_m.*nan"):
        beam_substeps.layer_scan_task(float("nan"))


def test_sls_study_substeps_help_and_a_quick_run_write_csv_figure_and_report(tmp_path, capsys):
    with pytest.raises(SystemExit):
        study.main(["substeps", "--help"])
    assert "as the most sls-bench's row f could reach" in " ".join(capsys.readouterr().out.split())
    doc = tmp_path / "substeps.md"
    assert study.main(["substeps", "--quick", "--repeats", "1", "--no-progress", "--out", str(tmp_path),
                       "--doc", str(doc)]) == 0
    text = doc.read_text()
    assert "| 30 µm (the env's) | 7 |" in text and "sls-study substeps --quick" in text
    rows = np.genfromtxt(tmp_path / "substeps_easy.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert sorted(set(rows["substeps"].tolist())) == [1, 7, 27]
    assert (tmp_path / "substeps_easy.png").stat().st_size > 10_000
    assert study.main(["substeps", "--repeats", "0"]) == 2
    assert "--repeats must be at least 1, got 0" in capsys.readouterr().err
