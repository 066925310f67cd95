"""The cold-start timer reports each env's first step and the compiling within it."""

import pytest

from sls_env.accuracy import cold_start


def test_a_first_step_reports_its_seconds_and_the_compiling_within_them():
    (env_id, members, seconds, compiling_s), = cold_start.first_steps([("sls_env/StaticSpot-v1", 1)], None)
    assert (env_id, members) == ("sls_env/StaticSpot-v1", 1)
    assert seconds > 0.0 and 0.0 <= compiling_s <= seconds
    table = cold_start.report({"cold": [[(env_id, members, seconds, compiling_s)]],
                               "warm": [[(env_id, members, seconds / 2, 0.0)]]})
    assert "sls_env/StaticSpot-v1" in table and "all, in one process" in table


@pytest.mark.parametrize("argv, message", [(["--runs", "0"], "--runs must be at least 1, got 0"),
                                           (["--members", "0"], "members must be at least 1, got 0")])
def test_bad_counts_are_refused_naming_the_value(argv, message, capsys):
    with pytest.raises(SystemExit):
        cold_start.main(argv)
    assert message in capsys.readouterr().err
