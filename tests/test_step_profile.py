"""``sls-study profile``: the parts add up to the whole, the compiled parts of a LayerScan
step are where its time goes, and bad arguments are refused in one line."""

import pytest

from sls_env.accuracy.step_profile import (
    BETWEEN,
    MULTIRATE_PHASES,
    MULTIRATE_REST,
    PARTS,
    format_profile,
    profile_steps,
)
from sls_env.cli import study


def test_the_parts_of_a_layer_scan_step_add_up_to_the_whole():
    profile = profile_steps("sls_env/LayerScan-v1", num_envs=2, steps=12, warm_steps=2)
    assert [row.part for row in profile.rows if row.share > 0] != []
    assert {row.part for row in profile.rows} == {part for part, _ in PARTS} | {BETWEEN}
    assert sum(row.share for row in profile.rows) == pytest.approx(1.0, abs=1e-12)
    shares = {row.part: row.share for row in profile.rows}
    # a 5000-particle bed: the compiled physics, not the Python around it, takes the time
    assert shares["conduction (RKL2 stages)"] > shares[BETWEEN] / 4
    table = format_profile(profile)
    assert "| part | share |" in table and "LayerScan-v1, 2-member vector env" in table


def test_a_drawn_path_spends_its_resets_in_the_beam_lookups():
    # hard draws a path every episode: its resets look the beam up, through the depth
    # footprint's ray sums among others, which the profile must count as lookups
    profile = profile_steps("sls_env/LayerScan-v1", num_envs=1, steps=80, warm_steps=2, difficulty="hard")
    shares = {row.part: row.share for row in profile.rows}
    assert shares["beam-path lookups (resets)"] > 0.01
    assert "LayerScan-v1 hard, 1-member vector env" in format_profile(profile)


def test_the_multirate_split_s_phases_add_up_to_its_step():
    profile = profile_steps("sls_env/LayerScan-v1", num_envs=2, steps=12, warm_steps=2, fidelity="multirate")
    phases = {row.part: row.share for row in profile.phases}
    assert list(phases) == [phase for phase, _ in MULTIRATE_PHASES] + [MULTIRATE_REST]
    assert sum(phases.values()) == pytest.approx(1.0, abs=1e-12)
    # every control step splits the bed, substeps the near set and steps the far field
    assert all(share > 0.0 for share in phases.values()), phases
    assert profile.fused_ms_per_step is None  # the split runs its substeps from Python
    table = format_profile(profile)
    assert "fidelity 'multirate'" in table and "| phase | share |" in table
    assert profile_steps("sls_env/LayerScan-v1", num_envs=1, steps=2, warm_steps=1).phases is None


@pytest.mark.parametrize("argv, words", [(["--env-id", "CartPole-v1"], ["--env-id", "'CartPole-v1'"]),
                                         (["--num-envs", "0"], ["--num-envs", "at least 1", "0"]),
                                         (["--steps", "-3"], ["--steps", "-3"]),
                                         (["--difficulty", "extreme"], ["--difficulty", "'extreme'", "easy"]),
                                         (["--fidelity", "exact"], ["--fidelity", "'exact'", "'multirate'"])])
def test_bad_arguments_are_refused_in_one_line(argv, words, capsys):
    assert study.main(["profile", *argv]) == 2
    error = capsys.readouterr().err.strip()
    assert error.count("\n") == 0 and error.startswith("sls-study profile: error:")
    for word in words:
        assert word in error
