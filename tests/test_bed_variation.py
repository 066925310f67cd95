"""The bed-variation study runs the same episodes on two packings and refuses what it
cannot run, naming it."""

import pytest
from helpers import mirrored_process_bed

from sls_env.accuracy import bed_variation


@pytest.fixture(scope="module")
def mirrored_bed(tmp_path_factory):
    """The shipped bed mirrored in x: another packing, every sphere moved, the same box."""
    path = tmp_path_factory.mktemp("beds") / "mirrored.npz"
    mirrored_process_bed(path)
    return path


def test_the_same_episodes_on_the_shipped_bed_give_a_paired_difference_of_zero():
    shipped = bed_variation.scores(None, (16.0,), [1, 2], "easy")[16.0]
    again = bed_variation.scores(None, (16.0,), [1, 2], "easy")[16.0]
    assert (shipped == again).all() and 0.0 < shipped.min() < 1.0


def test_a_second_packing_is_run_on_the_same_episodes_and_reported(mirrored_bed, capsys):
    assert bed_variation.main(["--beds", str(mirrored_bed), "--powers", "16", "--episodes", "2"]) == 0
    table = capsys.readouterr().out
    assert "| 16 | shipped |" in table and f"| 16 | {mirrored_bed} |" in table
    assert "LayerScan-v1 at easy, 2 episodes a bed" in table
    assert "| 19 | shipped |" not in table and "s − s at 16 W" in table  # one power: no contrast rows

    assert bed_variation.main(["--beds", str(mirrored_bed), "--powers", "13", "16", "--episodes", "2"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 16 | ")]
    assert len(rows) == 4  # each bed's s at 16 W, then its contrast with 13 W
    moved = [row.removesuffix(" |").split(" | ")[-1] for row in rows[2:]]
    assert moved[0] == "–" and moved[1].startswith(("+", "-"))


@pytest.mark.parametrize("argv, message", [
    (["--beds", "nowhere.npz"], "--beds: no file nowhere.npz"),
    (["--beds", "x.npz", "--episodes", "1"], "--episodes must be at least 2 (a spread needs two), got 1"),
    (["--beds", "x.npz", "--powers", "-1"], "--powers must lie in [0, 30] W (the task's largest power), got -1"),
    (["--beds", "x.npz", "--difficulty", "extreme"], "--difficulty must be one of easy, medium, hard, got 'extreme'"),
])
def test_bad_arguments_are_refused_naming_the_value(argv, message, capsys):
    with pytest.raises(SystemExit):
        bed_variation.main(argv)
    assert message in capsys.readouterr().err
