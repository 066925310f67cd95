"""``sls-rollout`` simulates exactly the exposure it is asked for, or refuses in one line
before any work; a run that breaks down, or a disk that fills, ends in one line too."""

import errno

import meshio
import pytest

from sls_env.cli import rollout
from sls_env.cli.run_folder import LOCK_FILE, OWNER_FILE
from sls_env.dem.vtk_output import ParticleSeriesWriter, read_pvd


def printed_times_ms(output):
    """The time column of the rollout's table."""
    return [float(line.split()[0]) for line in output.strip().splitlines()[1:]]


@pytest.mark.parametrize(
    "duration_ms, report_ms, step_ms, plan",
    [
        (6.0, 1.0, 0.01, [100] * 6),  # the default: 6 reports of 100 steps
        (3.0, 1.0, 0.5, [2, 2, 2]),
        (2.5, 1.0, 0.1, [10, 10, 5]),  # a last, shorter report at the duration itself
        (0.3, 0.1, 0.1, [1, 1, 1]),  # 0.3 / 0.1 is 2.9999999999999996 in floating point
        (1.0, 2.0, 0.5, [2]),  # an interval past the duration reports at the duration
    ],
)
def test_the_plan_adds_up_to_the_duration(duration_ms, report_ms, step_ms, plan):
    assert rollout.report_plan(duration_ms, report_ms, step_ms) == plan
    assert sum(plan) * step_ms == pytest.approx(duration_ms, rel=1e-12)


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--report-every-ms", "0.0001", "--duration-ms", "1"], "--report-every-ms"),  # ran 100 ms before
        (["--step-ms", "0.7", "--report-every-ms", "1", "--duration-ms", "3"], "--report-every-ms"),  # 2.10 ms
        (["--step-ms", "1.32"], "--report-every-ms"),  # ended at 7.92 ms
        (["--step-ms", "0.4", "--report-every-ms", "0.8", "--duration-ms", "1"], "--duration-ms"),
    ],
)
def test_times_that_are_not_whole_steps_are_refused_before_any_work(argv, flag, capsys, monkeypatch):
    def no_work(*args, **kwargs):
        raise AssertionError("the scene was built for a refused run")

    monkeypatch.setattr(rollout, "paper_scene", no_work)
    with pytest.raises(SystemExit) as exit_info:
        rollout.main(argv)
    assert exit_info.value.code == 2
    error = capsys.readouterr().err.strip().splitlines()[-1]
    assert error.startswith(f"sls-rollout: error: {flag} must be a whole number")


def test_the_run_ends_at_the_duration_asked_for(capsys):
    assert rollout.main(["--duration-ms", "0.25", "--report-every-ms", "0.1", "--step-ms", "0.01"]) == 0
    assert printed_times_ms(capsys.readouterr().out) == [0.0, 0.1, 0.2, 0.25]


def test_a_runaway_power_ends_in_one_line(capsys):
    """At 1 MW the bed heats past what the explicit step can hold within one step."""
    assert rollout.main(["--power-w", "1e6", "--duration-ms", "0.1", "--report-every-ms", "0.05"]) == 1
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    assert lines[0].startswith("sls-rollout: error: the run stopped at 0.01 ms at 1e+06 W: ")
    assert "stability bound" in lines[0]


def test_a_shorter_series_leaves_no_frame_of_an_older_one(tmp_path):
    directory = tmp_path / "frames"
    assert rollout.main(["--duration-ms", "0.2", "--report-every-ms", "0.05", "--vtk", str(directory)]) == 0
    assert len(list(directory.glob("particles_*.vtu"))) == 5
    (directory / "particles_notes.vtu").write_text("a file of the user's, not a frame")
    assert rollout.main(["--duration-ms", "0.1", "--report-every-ms", "0.05", "--vtk", str(directory)]) == 0
    listed = sorted(path.name for _, path in read_pvd(directory / "particles.pvd"))
    frames = sorted(path.name for path in directory.glob("particles_0*.vtu"))
    assert listed == frames == ["particles_000000.vtu", "particles_000001.vtu", "particles_000002.vtu"]
    assert (directory / "particles_notes.vtu").exists()


def full_disk_after(frames):
    """A meshio.write that writes ``frames`` frames, then half a file and fails as a full disk does."""
    real_write = meshio.write
    written = []

    def write(path, mesh, **keywords):
        if len(written) >= frames:
            with open(path, "w") as partial:
                partial.write("<?xml version")
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        written.append(path)
        return real_write(path, mesh, **keywords)

    return write


def test_a_full_disk_ends_in_one_line_and_leaves_no_truncated_frame(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(meshio, "write", full_disk_after(2))
    directory = tmp_path / "frames"
    assert rollout.main(["--duration-ms", "0.2", "--report-every-ms", "0.05", "--vtk", str(directory)]) == 1
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err
    assert lines[0].startswith("sls-rollout: error: could not write the --vtk series: No space left on device")
    assert sorted(path.name for path in directory.iterdir() if path.name not in (OWNER_FILE, LOCK_FILE)) == [
        "particles.pvd", "particles_000000.vtu", "particles_000001.vtu"]
    assert [path.name for _, path in read_pvd(directory / "particles.pvd")] == [
        "particles_000000.vtu", "particles_000001.vtu"]


def test_the_writer_removes_a_partial_frame(tmp_path, monkeypatch):
    monkeypatch.setattr(meshio, "write", full_disk_after(0))
    writer = ParticleSeriesWriter(tmp_path, [[0.0, 0.0]], 1e-5)
    with pytest.raises(OSError):
        writer.write(0.0, [300.0])
    assert list(tmp_path.iterdir()) == []

