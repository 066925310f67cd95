"""The fused-substep timer times both ways and refuses what it cannot time, naming it."""

import pytest

from sls_env.accuracy import fused_substeps


def test_a_case_is_timed_both_ways_block_by_block():
    fused, looped = fused_substeps.time_case("sls_env/ScanTrack-v1", "easy", 2, blocks=2, seconds_a_block=0.02,
                                             warm_steps=2)
    assert len(fused) == len(looped) == 2 and min(fused + looped) > 0.0
    table = fused_substeps.report([(("sls_env/ScanTrack-v1", "easy", 2), fused, looped)])
    assert "| ScanTrack-v1 easy, 2 members |" in table


@pytest.mark.parametrize("argv, message", [
    (["--blocks", "0"], "--blocks must be at least 1, got 0"),
    (["--case", "sls_env/LayerScan-v1:extreme:8"], "difficulty must be one of easy, medium, hard, got 'extreme'"),
    (["--case", "sls_env/LayerScan-v1:easy:0"], "members must be a whole number of at least 1, got '0'"),
    (["--case", "LayerScan-v1"], "a case is env_id:difficulty:members"),
    (["--case", "CartPole-v1:easy:1"], "a registered sls_env env, got 'CartPole-v1'"),
    (["--case", "sls_env/StaticSpot-v1:easy:1"], "does not fuse its substeps"),
])
def test_bad_cases_are_refused_naming_the_value(argv, message, capsys):
    with pytest.raises(SystemExit):
        fused_substeps.main(argv)
    assert message in capsys.readouterr().err
