"""Studies (twincell study): a study file checked before any trial; trials that do not
depend on how many workers ran them; a study stopped with SIGINT and resumed, and one
whose worker was SIGKILLed mid-trial, giving the same trials as one never disturbed;
best.toml runnable to the same figure. paper_sim, kinematic: a few seconds a trial."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenes import SCENES_DIR
from twin.campaigns.studies import StudyError, load_study
from twin.cli import main

ROOT = Path(__file__).resolve().parents[1]


def _study(folder: Path, trials: int = 4, extra: str = "", param: str | None = None) -> Path:
    path = folder / "study.toml"
    param = param or 'key = "control.v7_m_s"\nrange = [0.15, 0.5]'
    path.write_text(
        f'name = "v7"\nscene = "{SCENES_DIR / "paper_sim.toml"}"\nmode = "kinematic"\n'
        f'sampler = "tpe"\ntrials = {trials}\nbatch = 2\nseed = 3\nkeep = "best"\n'
        f"[[param]]\n{param}\n"
        '[[param]]\nkey = "control.thresholds[0]"\nrange = [0.6, 0.9]\nstep = 0.05\n'
        '[[objective]]\nkey = "system.q7.travel_m"\n'
        '[[constraint]]\nkey = "system.completed"\nequals = true\n' + extra
    )
    return path


def _rows(folder: Path) -> list[tuple]:
    """The trials' values and figures (not their seconds or workers)."""
    with open(folder / "trials.csv", newline="") as f:
        return [tuple(r[:6]) + (r[6],) for r in csv.reader(f)][1:]


def test_a_bad_study_is_refused_before_any_trial(tmp_path):
    with pytest.raises(StudyError, match="no key 'v8_m_s'"):
        load_study(_study(tmp_path, param='key = "control.v8_m_s"\nrange = [0.1, 0.2]'))
    with pytest.raises(StudyError, match="the scene reader refuses it"):
        load_study(_study(tmp_path, param='key = "control.dt_s"\nrange = [-0.01, 0.01]'))
    bad = _study(tmp_path, extra='[[objective]]\nkey = "system.D_parts_max_mm"\n')
    with pytest.raises(StudyError, match="D_parts_max_mm"):
        load_study(bad)
    assert main(["study", str(bad), "-o", str(tmp_path / "out")]) == 1
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The study undisturbed, on 2 workers: its file and its folder."""
    folder = tmp_path_factory.mktemp("study")
    study = _study(folder)
    assert main(["study", str(study), "-o", str(folder / "two"), "--workers", "2"]) == 0
    return study, folder / "two"


def test_trials_do_not_depend_on_the_workers_and_best_runs(reference, tmp_path):
    study, two = reference
    assert main(["study", str(study), "-o", str(tmp_path / "one"), "--workers", "1"]) == 0
    one = _rows(tmp_path / "one")
    assert len(one) == 4 and one == _rows(two)
    assert {r[6] for r in one} == {"complete"}
    # best.toml is the base scene with the best values: it runs to the same figure
    best = min((r for r in one if r[5] == "True"), key=lambda r: float(r[3]))
    # keep = "best": the best trial's run folder alone is kept (every trial's scene and log)
    runs = sorted(p.parent.name for p in (tmp_path / "one" / "trials").glob("*/run"))
    assert runs == [f"{int(best[0]):05d}"]
    assert len(list((tmp_path / "one" / "trials").glob("*/run.log"))) == 4
    out = tmp_path / "best_run"
    assert main(["run", str(tmp_path / "one" / "best.toml"), "--kinematic", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases"]["system"]["q7"]["travel_m"] == pytest.approx(float(best[3]), abs=1e-9)
    page = (tmp_path / "one" / "study.html").read_text()
    assert page.count("data:image/png") == 3 and "best: trial" in page
    # the study is there: a second start without --resume says so
    assert main(["study", str(study), "-o", str(tmp_path / "one")]) == 1


# The driver as a terminal starts it: Ctrl-C raising KeyboardInterrupt (a suite started in
# the background inherits SIGINT ignored, and would pass it on)
_AS_AT_A_TERMINAL = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
    "from twin.cli.launch import main; sys.argv = ['twincell', *sys.argv[1:]]; sys.exit(main())"
)


def _driver(study: Path, out: Path, *more: str) -> subprocess.Popen:
    cmd = [sys.executable, "-c", _AS_AT_A_TERMINAL, "study", str(study), "-o", str(out), *more]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _wait_rows(out: Path, n: int, proc: subprocess.Popen, timeout_s: float = 300.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "trials.csv").is_file() and len(_rows(out)) >= n:
            return
        time.sleep(0.1)
    raise AssertionError(f"{n} trials were not written in time")


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.append(int(d.name))
    return out


def test_a_stopped_study_resumes_and_a_killed_worker_is_run_again(reference, tmp_path):
    study, ref = reference
    # SIGINT once the first batch is told: the folder consistent, then --resume
    out = tmp_path / "stopped"
    proc = _driver(study, out, "--workers", "2")
    try:
        _wait_rows(out, 2, proc)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 130
    finally:
        proc.kill()
    assert sum(r[6] == "complete" for r in _rows(out)) < 4  # (the rest asked, running)
    assert main(["study", str(study), "-o", str(out), "--workers", "2", "--resume"]) == 0
    assert _rows(out) == _rows(ref)
    # SIGTERM (a batch system ending the job) stops it the same way, and says so
    out = tmp_path / "terminated"
    cmd = [
        sys.executable,
        "-m",
        "twin.cli.launch",
        "study",
        str(study),
        "-o",
        str(out),
        "--workers",
        "2",
    ]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    try:
        _wait_rows(out, 2, proc)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 143, err
        assert "stopped by SIGTERM" in err
        assert sum(r[6] == "complete" for r in _rows(out)) < 4
    finally:
        proc.kill()
    # a worker SIGKILLed in the middle of a trial (the second batch's begun): the trials
    # of the broken pool are run again
    out = tmp_path / "killed"
    proc = _driver(study, out, "--workers", "2")
    try:
        _wait_rows(out, 2, proc)
        deadline = time.monotonic() + 60
        while not (out / "trials" / "00003" / "scene.toml").is_file():
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.02)
        workers = []
        while not workers and time.monotonic() < deadline:
            workers = [
                p
                for p in _children(proc.pid)
                if "spawn_main" in Path(f"/proc/{p}/cmdline").read_text(errors="replace")
            ]
            time.sleep(0.05)
        assert workers, "no worker process found"
        os.kill(workers[0], signal.SIGKILL)
        assert proc.wait(300) == 0
    finally:
        proc.kill()
    assert _rows(out) == _rows(ref)
    with open(out / "trials.csv", newline="") as f:
        workers = {r["worker"] for r in csv.DictReader(f)}
    assert len(workers) >= 3  # (the first pool's two, then the new pool's)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_study_on_a_dask_cluster_survives_a_killed_worker(reference, tmp_path):
    """A Dask scheduler and two workers on 127.0.0.1 (the ``dask`` command, real
    processes); one SIGKILLed in the middle of a trial: the same trials as the local run."""
    study, ref = reference
    dask = str(Path(sys.executable).with_name("dask"))
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "cwd": ROOT}
    # Dask's own re-run of a lost worker's task off: the driver's (twin.campaigns.executors) runs it
    # again, on KilledWorker
    env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    env["DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES"] = "0"
    procs = [
        subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=env,
            **quiet,
        )
    ]
    try:
        from distributed import Client

        for name in ("w1", "w2"):
            procs.append(
                subprocess.Popen(
                    [
                        dask,
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--name",
                        name,
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    env=env,
                    **quiet,
                )  # fmt: skip
            )
        with Client(address, timeout="60s") as c:
            c.wait_for_workers(2, timeout=120)
        workers = {p.pid: p for p in procs[1:]}
        out = tmp_path / "cluster"
        proc = _driver(study, out, "--cluster", address)
        procs.append(proc)
        _wait_rows(out, 2, proc)
        deadline = time.monotonic() + 60
        while not (out / "trials" / "00003" / "run.log").is_file():
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.02)
        # the second batch's two trials are on the two workers: either is mid-trial
        killed = min(workers)
        os.kill(killed, signal.SIGKILL)
        assert proc.wait(300) == 0
    finally:
        for p in procs:
            p.kill()
            p.wait(30)
    assert _rows(out) == _rows(ref)
    with open(out / "trials.csv", newline="") as f:
        by = {int(r["number"]): r["worker"] for r in csv.DictReader(f)}
    survivor = max(workers)
    # the killed worker's trial ran again on the other; the second batch's both there
    assert by[2].endswith(f":{survivor}") and by[3].endswith(f":{survivor}"), by
    assert all(w.split(":")[-1] in {str(killed), str(survivor)} for w in by.values()), by


def test_an_event_order_is_a_constraint(tmp_path):
    from control.errors import TwincellError
    from twin.campaigns.studies.keys import order_missing, summary_value
    from twin.campaigns.studies.spec import Constraint

    events = [
        {"kind": "boundary", "time_s": 9.0},
        {"kind": "joint_limit", "time_s": 1.0, "joint": 4},
        {"kind": "wrist_singularity", "time_s": 2.0},
        {"kind": "jump", "time_s": 1.1, "joint": 4},
        {"kind": "joint_limit", "time_s": 5.0, "joint": 4},
    ]
    seq = summary_value({"cases": {"held": {"events": events}}}, "held.sequence")
    assert seq == ["joint_limit.q4", "jump.q4", "wrist_singularity", "joint_limit.q4", "boundary"]
    assert order_missing(seq, ["joint_limit.q4", "joint_limit.q4", "boundary"]) == 0
    assert order_missing(seq, ["boundary", "joint_limit.q4"]) == 1  # (the order matters)
    assert order_missing(seq, ["joint_limit.q4"] * 3 + ["boundary"]) == 1
    c = Constraint("held.sequence", order=("wrist_singularity", "boundary"))
    assert c.violation(seq) == 0.0 and c.violation([]) == 2.0 and c.violation(None) == 2.0
    # an order names event kinds, and only a sequence has one
    order = '[[constraint]]\nkey = "held.sequence"\norder = ["joint_limit.q9"]\n'
    with pytest.raises(TwincellError, match="KIND or KIND.qN"):
        load_study(_study(tmp_path, extra=order))
    wrong = '[[constraint]]\nkey = "held.completed"\norder = ["boundary"]\n'
    with pytest.raises(TwincellError, match="an order is for a CASE.sequence key"):
        load_study(_study(tmp_path, extra=wrong))
    ok = '[[constraint]]\nkey = "held.sequence"\norder = ["wrist_singularity", "boundary"]\n'
    assert load_study(_study(tmp_path, extra=ok)).constraints[-1].order == (
        "wrist_singularity",
        "boundary",
    )


@pytest.mark.parametrize(
    "path", sorted((SCENES_DIR / "studies").glob("*.toml")), ids=lambda p: p.stem
)
def test_the_shipped_studies_load(path):
    """Every key in the shipped study files is the scene's, every range end the scene
    reader takes, every objective and constraint a summary's."""
    study = load_study(path)
    assert study.params and study.objectives and study.trials >= study.batch


def test_a_shift_moves_several_keys_together(tmp_path):
    """A param with ``shift``: one amount added to each of its keys (the parts and the
    camera moved together), checked like a key."""
    from control.errors import TwincellError
    from twin.campaigns.studies.spec import scene_values, scene_with

    def study(param: str) -> Path:
        path = tmp_path / "shift.toml"
        path.write_text(
            f'scene = "{SCENES_DIR / "rv2fb_cell.toml"}"\ntrials = 2\nbatch = 2\n'
            f'[[param]]\n{param}\n[[objective]]\nkey = "system.D_part_max_mm"\n'
        )
        return path

    keys = '["part[0].position_m[1]", "camera.position_m[1]", "camera.target_m[1]"]'
    s = load_study(study(f'name = "cell_y"\nshift = {keys}\nrange = [-0.02, 0.0]'))
    cover_y, camera_y = s.base["part"][0]["position_m"][1], s.base["camera"]["target_m"][1]
    values = scene_values(s, {"cell_y": -0.01})
    assert values == pytest.approx(
        {
            "part[0].position_m[1]": cover_y - 0.01,
            "camera.position_m[1]": camera_y - 0.01,
            "camera.target_m[1]": camera_y - 0.01,
        }  # fmt: skip
    )
    data = scene_with(s, {"cell_y": -0.01})
    assert data["camera"]["target_m"][1] == pytest.approx(camera_y - 0.01)
    assert data["part"][1]["position_m"][1] == pytest.approx(0.378)  # (not shifted)
    with pytest.raises(TwincellError, match="a shift has a name"):
        load_study(study(f'name = "y"\nkey = "vision.tilt_deg"\nshift = {keys}\nrange = [0, 1]'))
    with pytest.raises(StudyError, match="is not a number"):
        load_study(study('name = "m"\nshift = ["vision.b_mode"]\nrange = [0.0, 1.0]'))
    with pytest.raises(StudyError, match="no key 'position'"):
        load_study(study('name = "m"\nshift = ["camera.position"]\nrange = [0.0, 1.0]'))


def test_a_same_writes_one_value_to_several_keys_whatever_the_base_has(tmp_path):
    """A param with ``same``: its value written to each of its keys (the camera right
    over the part), so the trial does not depend on the base scene's values of them."""
    from control.errors import TwincellError
    from twin.campaigns.studies.spec import scene_values, scene_with

    def study(param: str):
        path = tmp_path / "same.toml"
        path.write_text(
            f'name = "s"\nscene = "{SCENES_DIR / "rv2fb_cell.toml"}"\nmode = "kinematic"\n'
            f"trials = 2\nbatch = 2\n[[param]]\n{param}\n"
            '[[objective]]\nkey = "system.D_max_mm"\n'
        )
        return load_study(path)

    keys = '["part[0].position_m[0]", "camera.position_m[0]", "camera.target_m[0]"]'
    s = study(f'name = "cover_x"\nsame = {keys}\nrange = [-0.25, -0.15]')
    assert scene_values(s, {"cover_x": -0.2}) == {
        "part[0].position_m[0]": -0.2,
        "camera.position_m[0]": -0.2,
        "camera.target_m[0]": -0.2,
    }
    data = scene_with(s, {"cover_x": -0.2})
    assert data["camera"]["target_m"][0] == data["part"][0]["position_m"][0] == -0.2
    with pytest.raises(TwincellError, match="a same has a name"):
        study(f'name = "x"\nkey = "vision.tilt_deg"\nsame = {keys}\nrange = [0, 1]')
    with pytest.raises(StudyError, match="no key 'position'"):
        study('name = "m"\nsame = ["camera.position"]\nrange = [0.0, 1.0]')


def test_a_run_that_ends_before_a_case_leaves_that_case_s_figures_null(tmp_path):
    """The held case refused at its first picture (the camera moved across the belt so the
    cover touches the picture's border): the run has no system case. The trial is
    complete with the held case's figures, the system's null (its constraints unmet), and
    says why."""
    study = tmp_path / "cut.toml"
    study.write_text(
        f'name = "cut"\nscene = "{SCENES_DIR / "rv2fb_cell.toml"}"\nmode = "kinematic"\n'
        'sampler = "random"\ntrials = 1\nbatch = 1\nseed = 1\nkeep = "none"\n'
        '[[param]]\nkey = "camera.position_m[1]"\nchoices = [0.52]\n'
        '[[param]]\nkey = "camera.target_m[1]"\nchoices = [0.52]\n'
        '[[objective]]\nkey = "held.indicators_max.J3"\ndirection = "maximize"\n'
        '[[constraint]]\nkey = "system.completed"\nequals = true\n'
    )
    out = tmp_path / "out"
    assert main(["study", str(study), "-o", str(out), "--workers", "1"]) == 3  # none feasible
    with open(out / "trials.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["status"] == "complete", row
    assert 0.0 < float(row["held.indicators_max.J3"]) < 1.0
    assert row["system.completed"] == "" and row["feasible"] == "False", row
    assert row["error"].startswith("the run ended before its system case: "), row
    assert "touches the image border" in row["error"], row


def test_a_stop_while_a_batch_is_asked_waits_for_the_batch():
    """SIGTERM sent from another thread (as the kernel may hand a process's signal to any
    of its threads) while a batch is asked: acted on once the batch is whole, not
    between two of its asks."""
    import threading

    from twin.campaigns.studies.driver import _deferred_stop

    class StoppedError(Exception):
        pass

    def stop(signum, frame):
        raise StoppedError

    before = signal.signal(signal.SIGTERM, stop)
    asked = []
    try:
        with pytest.raises(StoppedError), _deferred_stop():
            t = threading.Thread(target=os.kill, args=(os.getpid(), signal.SIGTERM))
            t.start()
            t.join()
            for k in range(200):  # (bytecodes run: a handler let through fires here)
                time.sleep(0.001)
                asked.append(k)
    finally:
        signal.signal(signal.SIGTERM, before)
    assert len(asked) == 200
