"""The env package's commands own their output folders as the agents' commands do
(:mod:`sls_env.cli.run_folder`): another command's folder, or one holding files they do not
write, is refused in one line with status 2 before any work; a folder of only their own
files (the committed docs/figures/<name>, which hold no owner record) is taken as theirs; a
folder another run is writing into now is refused; --force replaces what is there. The work
itself is replaced by a stand-in, so that these run in a fraction of a second."""

import fcntl
import json

import pytest

from sls_env.cli import physics, reproduce, rollout, study
from sls_env.cli.run_folder import LOCK_FILE, OWNER_FILE, claim_run_folder


def _reproduce(folder):
    return reproduce, "_reproduce", "sls-reproduce", ["--out", str(folder), "--quick"], "--out"


def _physics(folder):
    return physics, "_validate", "sls-physics", ["--quick", "--out", str(folder), "--doc",
                                                 str(folder.parent / "physics.md")], "--out"


def _accuracy(folder):
    return study, "_study", "sls-study accuracy", ["accuracy", "--quick", "--out", str(folder), "--doc",
                                                   str(folder.parent / "accuracy.md")], "--out"


def _substeps(folder):
    return study, "_study", "sls-study substeps", ["substeps", "--quick", "--out", str(folder), "--doc",
                                                   str(folder.parent / "substeps.md")], "--out"


def _rollout(folder):
    return rollout, "_run", "sls-rollout", ["--duration-ms", "0.1", "--report-every-ms", "0.05", "--vtk",
                                            str(folder)], "--vtk"


COMMANDS = {"sls-reproduce": (_reproduce, ["center_temperature.csv", "fig10_center_temperature.png",
                                           "physical_table.md"]),
            "sls-physics": (_physics, ["continuum.png", "melting_plateau.png", "neck_growth.png"]),
            "sls-study accuracy": (_accuracy, ["accuracy.csv", "error_vs_time.png"]),
            "sls-study substeps": (_substeps, ["substeps_easy.csv", "substeps_hard.png"]),
            "sls-rollout": (_rollout, ["particles.pvd", "particles_000000.vtu", "particles_000001.vtu"])}
"""Each command and files it writes into its folder, as a folder of its own holds them."""


@pytest.fixture(params=COMMANDS)
def command(request, tmp_path, monkeypatch):
    """The command's (module, prog, argv, flag, own file names, folder, the work's calls)
    with its work replaced by a stand-in that records that it ran."""
    build, own = COMMANDS[request.param]
    folder = tmp_path / "out"
    module, work, prog, argv, flag = build(folder)
    calls = []
    monkeypatch.setattr(module, work, lambda *args: calls.append(args) or 0)
    return module, prog, argv, flag, own, folder, calls


def refusal(capsys, prog):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"{prog}: error: "), err
    return err[0]


def test_another_commands_folder_is_refused_before_any_work(command, capsys):
    module, prog, argv, flag, _, folder, calls = command
    with claim_run_folder(folder, "sls-train", {"env_id": "sls_env/StaticSpot-v1", "difficulty": "easy"}):
        (folder / "final_model.zip").write_bytes(b"a model")
    assert module.main(argv) == 2
    line = refusal(capsys, prog)
    assert f"{flag} {str(folder)!r} holds another run, sls-train" in line and "--force" in line
    assert calls == [] and (folder / "final_model.zip").exists()


def test_a_folder_with_a_foreign_file_is_refused_naming_it(command, capsys):
    module, prog, argv, _, own, folder, calls = command
    folder.mkdir()
    for name in [*own, "notes.txt"]:
        (folder / name).write_text("x")
    assert module.main(argv) == 2
    assert "files of no run (" in refusal(capsys, prog) and calls == []
    assert sorted(path.name for path in folder.iterdir()) == sorted([*own, "notes.txt", LOCK_FILE])


def test_a_folder_of_its_own_files_is_taken_and_then_resumed(command, capsys):
    module, prog, argv, _, own, folder, calls = command
    folder.mkdir()
    for name in own:
        (folder / name).write_text("x")
    assert module.main(argv) == 0 and len(calls) == 1
    assert json.loads((folder / OWNER_FILE).read_text())["command"] == prog
    assert module.main(argv) == 0 and len(calls) == 2  # the same run again
    assert (folder / LOCK_FILE).read_text() == ""  # a finished run leaves no process id to differ by


def test_a_folder_in_use_is_refused(command, capsys):
    module, prog, argv, flag, _, folder, calls = command
    folder.mkdir()
    with open(folder / LOCK_FILE, "a+") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert module.main(argv) == 2
    assert f"{flag} {str(folder)!r} is in use by another run now" in refusal(capsys, prog) and calls == []


def test_force_replaces_another_run(command, capsys):
    module, prog, argv, _, _, folder, calls = command
    with claim_run_folder(folder, "sls-train", {"env_id": "sls_env/StaticSpot-v1"}):
        (folder / "final_model.zip").write_bytes(b"a model")
    assert module.main([*argv, "--force"]) == 0 and len(calls) == 1
    assert sorted(path.name for path in folder.iterdir()) == [OWNER_FILE, LOCK_FILE]
    assert json.loads((folder / OWNER_FILE).read_text())["command"] == prog


def test_a_run_of_other_settings_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(study, "_study", lambda *args: 0)
    out = str(tmp_path / "out")
    assert study.main(["substeps", "--quick", "--out", out, "--doc", str(tmp_path / "a.md")]) == 0
    assert study.main(["substeps", "--quick", "--difficulty", "hard", "--out", out, "--doc",
                       str(tmp_path / "a.md")]) == 2
    assert 'difficulty="easy"' in refusal(capsys, "sls-study substeps")


def test_a_reproduction_with_physical_extends_one_without(tmp_path, monkeypatch):
    monkeypatch.setattr(reproduce, "_reproduce", lambda args: 0)
    out = str(tmp_path / "out")
    assert reproduce.main(["--out", out, "--quick"]) == 0
    assert reproduce.main(["--out", out, "--quick", "--physical"]) == 0
