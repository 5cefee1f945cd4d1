"""File output under hostile conditions (issue 13): special files, symlinks, races, signals, modes."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from dynshape.cli import main
from dynshape.errors import OutputError
from dynshape.fileio import atomic_folder, atomic_write, check_output_file
from dynshape.report.markdown import is_report_folder

SRC = str(Path(__file__).resolve().parents[1] / "src")


def _write(fh):
    fh.write(b"data")


def _fake_report(folder: Path) -> Path:
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"results": {}, "section2": {}}))
    (folder / "report.md").write_text("# report\n")
    return folder


def test_a_fifo_is_refused_and_kept(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="FIFO"):
        atomic_write(fifo, _write)
    assert fifo.is_fifo()


def test_a_socket_is_refused(tmp_path):
    path = tmp_path / "s"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(path))
        with pytest.raises(OutputError, match="socket"):
            check_output_file(path)
    assert path.is_socket()


def test_a_device_is_refused_and_kept():
    before = os.stat("/dev/null")
    with pytest.raises(OutputError, match="character device"):
        atomic_write("/dev/null", _write)
    after = os.stat("/dev/null")
    assert after.st_rdev == before.st_rdev and after.st_ino == before.st_ino


def test_plan_out_dev_null_exits_2_before_planning(capsys):
    t = time.perf_counter()
    assert main(["plan", "--target", "0.5", "0.3", "--velocity", "1", "0", "--out", "/dev/null"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "not a regular file" in err and time.perf_counter() - t < 5


def test_a_symlink_is_refused_not_followed(tmp_path):
    real = tmp_path / "real.npz"
    real.write_bytes(b"keep")
    link = tmp_path / "link.npz"
    link.symlink_to(real)
    with pytest.raises(OutputError, match="symbolic link"):
        atomic_write(link, _write)
    assert link.is_symlink() and real.read_bytes() == b"keep"
    (tmp_path / "dirlink").symlink_to(tmp_path)
    with pytest.raises(OutputError, match="symbolic link"):
        with atomic_folder(tmp_path / "dirlink", force=True):
            pass


def test_files_and_folders_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write(tmp_path / "f", _write)
        with atomic_folder(tmp_path / "d") as tmp:
            (tmp / "sub").mkdir()
            (tmp / "sub" / "x").write_text("x")
        atomic_write(tmp_path / "d" / "y", _write)
    finally:
        os.umask(old)
    assert (tmp_path / "f").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "d").stat().st_mode & 0o777 == 0o755
    assert (tmp_path / "d" / "sub").stat().st_mode & 0o777 == 0o755
    assert (tmp_path / "d" / "y").stat().st_mode & 0o777 == 0o644


def test_force_replaces_only_a_report_folder(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("keep me")
    with pytest.raises(OutputError, match="holds no earlier report of this command"):
        with atomic_folder(mine, force=True, replaceable=is_report_folder):
            pass
    assert (mine / "thesis.tex").read_text() == "keep me"
    rep = _fake_report(tmp_path / "rep")
    with atomic_folder(rep, force=True, replaceable=is_report_folder) as tmp:
        (tmp / "new.txt").write_text("new")
    assert (rep / "new.txt").exists() and not (rep / "report.md").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine", "rep"]  # no .tmp / .old left


def test_force_swap_failure_keeps_the_old_report(tmp_path, monkeypatch):
    """A fault while the new folder moves in (here: the move itself fails) leaves the old report."""
    from dynshape import fileio

    rep = _fake_report(tmp_path / "rep")
    monkeypatch.setattr(fileio, "_renameat2", lambda *a: False)  # take the rename-aside path
    real_rename = os.rename

    def failing(src, dst):
        if Path(src).name.endswith(".tmp"):
            raise OSError(28, "No space left on device")
        return real_rename(src, dst)

    monkeypatch.setattr(fileio.os, "rename", failing)
    with pytest.raises(OutputError, match="No space left"):
        with atomic_folder(rep, force=True, replaceable=is_report_folder) as tmp:
            (tmp / "new.txt").write_text("new")
    assert is_report_folder(rep) and not (rep / "new.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_out_dot_force_is_refused_and_leaves_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["reproduce", "--out", ".", "--force", "--quiet"]) == 2
    assert "current folder" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_csv_equal_to_out_is_refused(tmp_path, capsys):
    out = tmp_path / "p.npz"
    argv = ["plan", "--target", "0.5", "0.3", "--velocity", "1", "0", "--out", str(out), "--csv"]
    assert main([*argv, str(out)]) == 2
    assert "--csv" in capsys.readouterr().err and not out.exists()
    assert main([*argv, str(tmp_path / "." / "p.npz")]) == 2


_RACER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from dynshape.cli import run_guarded
    from dynshape.fileio import atomic_folder

    def run():
        sync = Path(sys.argv[3])
        with atomic_folder(sys.argv[1]) as tmp:
            (tmp / "who").write_text(sys.argv[2])
            (sync / f"ready-{sys.argv[2]}").touch()  # inside the block: the checks have passed
            while not (sync / "go").exists():
                time.sleep(0.01)
        return 0

    sys.exit(run_guarded("reproduce", run))
""")


def test_two_concurrent_writers_exactly_one_wins(tmp_path):
    """Both writers pass their checks before either commits (a barrier, not a clock: an import can
    take seconds on a loaded machine); exactly one report lands, the other run says why."""
    work, sync = tmp_path / "work", tmp_path / "sync"
    work.mkdir()
    sync.mkdir()
    out = work / "same"
    env = {**os.environ, "PYTHONPATH": SRC}
    procs = [subprocess.Popen([sys.executable, "-c", _RACER, str(out), name, str(sync)], env=env,
                              stderr=subprocess.PIPE, text=True) for name in ("a", "b")]
    deadline = time.time() + 120
    while time.time() < deadline and not all((sync / f"ready-{n}").exists() for n in "ab"):
        time.sleep(0.02)
    (sync / "go").touch()
    results = [(p.wait(timeout=60), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in results)
    assert codes == [0, 2], results
    loser = next(err for rc, err in results if rc == 2)
    assert loser.count("\n") == 1 and "appeared while this run was writing" in loser
    winner = "ab"[[rc for rc, _ in results].index(0)]
    assert (out / "who").read_text() == winner
    assert sorted(p.name for p in work.iterdir()) == ["same"]


_SLOW = textwrap.dedent("""
    import sys, time
    from dynshape.cli import run_guarded
    from dynshape.fileio import atomic_folder

    def run():
        with atomic_folder(sys.argv[1]) as tmp:
            (tmp / "part").write_text("half")
            print("ready", flush=True)
            time.sleep(60)
        return 0

    sys.exit(run_guarded("reproduce", run))
""")


@pytest.mark.parametrize(("sig", "code", "word"), [(signal.SIGTERM, 143, "terminated"),
                                                   (signal.SIGINT, 130, "interrupted")])
def test_a_signal_during_the_write_removes_the_temporary_folder(tmp_path, sig, code, word):
    out = tmp_path / "rep"
    proc = subprocess.Popen([sys.executable, "-c", _SLOW, str(out)], env={**os.environ, "PYTHONPATH": SRC},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    proc.send_signal(sig)
    assert proc.wait(timeout=30) == code
    assert word in proc.stderr.read()
    assert list(tmp_path.iterdir()) == []


def test_a_full_disk_is_one_line_and_exit_2(capsys):
    from dynshape.cli import run_guarded

    def run():
        with open("/dev/full", "w") as fh:
            fh.write("x" * 100_000)
            fh.flush()
        return 0

    assert run_guarded("plan", run) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err


def test_mujoco_writes_no_log_file_in_the_working_folder(tmp_path, monkeypatch):
    import mujoco
    import numpy as np

    from dynshape.model import reference_arm
    from dynshape.simulation.plant import build_model

    monkeypatch.chdir(tmp_path)
    mj = build_model(reference_arm())
    d = mujoco.MjData(mj)
    d.qpos[:] = np.nan
    mujoco.mj_step(mj, d)  # MuJoCo warns: NaN in QPOS
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
