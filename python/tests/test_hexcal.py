"""The Python bindings: figures checked against the Rust engine and the CLI."""

import json
import math
import os
import pathlib
import re
import shutil
import subprocess
import sys
import threading
import time
import warnings

import numpy as np
import pytest

import hexcal

ROOT = pathlib.Path(__file__).resolve().parents[2]


def hexcal_bin():
    """The CLI: $HEXCAL_BIN, else target/release/hexcal, built if missing."""
    env = os.environ.get("HEXCAL_BIN")
    if env:
        return env
    exe = ROOT / "target" / "release" / "hexcal"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "hexcal"], cwd=ROOT, check=True)
    return str(exe)


def run_cli(*args, cwd):
    return subprocess.run([hexcal_bin(), *map(str, args)], cwd=cwd, capture_output=True, text=True)


@pytest.fixture(scope="module")
def cell(tmp_path_factory):
    """A noise-free M-I campaign written by the CLI: nominal and actual robots
    (U-joint defects kept exact, so that M-I models the data exactly),
    16 poses, the measurement file, and the CLI's calibration report."""
    d = tmp_path_factory.mktemp("cell")
    for args in (
        ["example-robot", "--out", "nominal.toml"],
        ["perturb", "--robot", "nominal.toml", "--seed", "3", "--keep", "d*", "beta*", "--out", "actual.toml"],
        ["poses", "--robot", "nominal.toml", "--count", "16", "--seed", "2", "--out", "poses.csv"],
        ["simulate", "--robot", "actual.toml", "--poses", "poses.csv", "--method", "m1",
         "--noise", "none", "--out", "data.csv"],
    ):
        r = run_cli(*args, cwd=d)
        assert r.returncode == 0, r.stderr
    r = run_cli("calibrate", "--robot", "nominal.toml", "--data", "data.csv", "--method", "m1",
                "--out", "cal.toml", "--report", "report.json", cwd=d)
    assert r.returncode == 0, r.stderr
    return d


def test_example_robot_and_params():
    r = hexcal.Robot.example()
    assert "hexcal example" in repr(r)
    p = r.params
    assert len(p) == 102  # 6 legs x 15 + 4 target frames x 3
    assert p["a1.z"] == 0.0 and p["gain1"] == 1.0
    assert list(p)[:3] == ["a1.x", "a1.y", "a1.z"]


def test_ik_fk_round_trip_10000_poses():
    r = hexcal.Robot.example()
    poses = hexcal.random_poses(r, 10_000, seed=7)
    assert poses.shape == (10_000, 6)
    legs = r.ik(poses)
    assert legs.shape == (10_000, 6)
    back = r.fk(legs)
    assert np.abs(back - poses).max() < 1e-9
    tracked = r.fk(legs[:500], track=True)
    assert np.abs(tracked - poses[:500]).max() < 1e-9


def test_homogeneous_matrices_give_the_same_legs():
    r = hexcal.Robot.example()
    poses = hexcal.random_poses(r, 100, seed=3)
    m = hexcal.pose_matrices(poses)
    assert m.shape == (100, 4, 4)
    assert np.abs(r.ik(m) - r.ik(poses)).max() < 1e-9


def test_ik_matches_the_cli(cell):
    r = hexcal.Robot.load(cell / "actual.toml")
    out = run_cli("ik", "--robot", "actual.toml", "--poses", "poses.csv", cwd=cell)
    assert out.returncode == 0, out.stderr
    rows = [l for l in out.stdout.splitlines() if l and not l.startswith("#")]
    header = rows[0].split(",")
    cli = np.array([[float(x) for x in l.split(",")] for l in rows[1:]])
    cli_legs = cli[:, [header.index(f"L{i}") for i in range(1, 7)]]
    poses = np.loadtxt(cell / "poses.csv", delimiter=",", comments="#", skiprows=1 + _comment_lines(cell / "poses.csv"))
    assert np.abs(r.ik(poses) - cli_legs).max() < 1e-9


def _comment_lines(path):
    n = 0
    for line in open(path):
        if line.startswith("#"):
            n += 1
        else:
            break
    return n


def test_noise_free_m1_equals_the_cli(cell):
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    cli = json.load(open(cell / "report.json"))
    cli_values = {p["name"]: p["value"] for p in cli["parameters"]}
    cal = hexcal.calibrate(nominal, cell / "data.csv", method="m1")
    assert cal.status == "trusted" == cli["verdict"]
    # The same inputs and options: the same run id as the command's.
    assert cal.run_id == cli["run_id"] and len(cal.run_id) == 16
    assert [n["kind"] for n in cal.notes] == [n["kind"] for n in cli["notes"]]
    assert "noise_free" in [n["kind"] for n in cal.notes]
    assert cal.rank == cli["rank"] == 42
    assert len(cal.unknowns) == cli["unknowns"] == 42
    for name, v in cal.params.items():
        assert abs(v - cli_values[name]) < 1e-9, name
    # The calibrated robot explains the noise-free readings (the actual
    # robot itself is in another gauge, so its parameters differ).
    assert np.abs(cal.residuals).max() < 1e-9
    assert cal.report()["rms_residual_mm"] == cli["rms_residual_mm"]
    # The predicted accuracy and the home pose, as the command reports them.
    ours, theirs = cal.report()["predicted_accuracy"], cli["predicted_accuracy"]
    assert ours["home"]["calibrated_pose"] == pytest.approx(theirs["home"]["calibrated_pose"], abs=1e-9)
    assert [f["frame"] for f in ours["frames"]] == [f["frame"] for f in theirs["frames"]] == ["base", "device", "target"]


def test_dataframe_and_dict_paths_give_the_file_result(cell):
    pd = pytest.importorskip("pandas")
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    frame = pd.read_csv(cell / "data.csv", comment="#")
    from_file = hexcal.calibrate(nominal, cell / "data.csv", method="m1").params
    from_frame = hexcal.calibrate(nominal, frame, method="m1").params
    from_dict = hexcal.calibrate(nominal, {c: frame[c].to_numpy() for c in frame.columns}, method="m1").params
    assert max(abs(from_frame[k] - from_file[k]) for k in from_file) < 1e-12
    assert max(abs(from_dict[k] - from_file[k]) for k in from_file) < 1e-12


def test_simulate_equals_the_cli_file(cell):
    pd = pytest.importorskip("pandas")
    actual = hexcal.Robot.load(cell / "actual.toml")
    poses = pd.read_csv(cell / "poses.csv", comment="#").to_numpy()
    sim = hexcal.simulate(actual, poses, method="m1", noise="none")
    cli = pd.read_csv(cell / "data.csv", comment="#")
    assert list(sim.columns) == list(cli.columns)
    assert np.abs(sim.to_numpy() - cli.to_numpy()).max() < 1e-9


def test_simulate_without_pandas_returns_a_dict(monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    r = hexcal.Robot.example()
    d = hexcal.simulate(r, hexcal.random_poses(r, 4, seed=1), method="m2", noise="none")
    assert isinstance(d, dict)
    assert "phi1.1" in d and d["L1"].shape == (4,)


def test_covariance_matches_std_and_monte_carlo_spread():
    """Reported standard deviations against the spread of 40 noisy
    calibrations of the same poses (within 35 %, the sampling error of a
    standard deviation from 40 draws being about 11 %)."""
    nominal = hexcal.Robot.example()
    actual = nominal.with_params({"l1": nominal.params["l1"] + 0.2, "b4.z": nominal.params["b4.z"] - 0.1})
    poses = hexcal.random_poses(nominal, 30, seed=5)
    first = None
    values = []
    for seed in range(1, 41):
        data = hexcal.simulate(actual, poses, method="m1", seed=seed)
        cal = hexcal.calibrate(nominal, data, method="m1")
        if first is None:
            first = cal
        values.append([cal.params["l1"], cal.params["b4.z"]])
    cov = first.covariance
    assert cov.shape == (len(cov.names), len(cov.names))
    for name, s in first.std.items():
        if name in cov.names:
            assert math.isclose(math.sqrt(cov.entry(name, name)), s, rel_tol=1e-9, abs_tol=1e-15)
    spread = np.std(np.array(values), axis=0, ddof=1)
    for k, name in enumerate(["l1", "b4.z"]):
        model = first.report()["parameters"][list(first.params).index(name)]["std_model"]
        assert 0.65 < spread[k] / model < 1.35, (name, spread[k], model)


def test_method_file_gives_the_builtin_result(cell, tmp_path):
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    f = tmp_path / "m1.toml"
    f.write_text(hexcal.method_toml("m1"))
    a = hexcal.calibrate(nominal, cell / "data.csv", method="m1").params
    b = hexcal.calibrate(nominal, cell / "data.csv", method=f).params
    assert max(abs(a[k] - b[k]) for k in a) < 1e-12


def test_report_html_and_table(cell, tmp_path):
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    cal = hexcal.calibrate(nominal, cell / "data.csv", method="m1")
    rep = cal.report()
    assert rep["format"] == "hexcal-report/1" and rep["command"] == "calibrate"
    assert cal.residuals.shape == (16, 6)
    assert np.abs(cal.residuals).max() < 1e-9
    cal.to_html(tmp_path / "r.html")
    assert "<svg" in (tmp_path / "r.html").read_text()
    assert "l1 " in cal.table() and "rank: 42 of 42 unknowns" in cal.table()


def test_robot_dict_and_file_round_trips(tmp_path):
    r = hexcal.Robot.example().with_params({"b2.y": 12.5})
    again = hexcal.Robot.from_dict(r.to_dict())
    assert again.params == r.params
    r.save(tmp_path / "r.toml")
    assert hexcal.Robot.load(tmp_path / "r.toml").params == r.params


def test_validate_held_out_data(cell):
    pd = pytest.importorskip("pandas")
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    actual = hexcal.Robot.load(cell / "actual.toml")
    cal = hexcal.calibrate(nominal, cell / "data.csv", method="m1")
    held_out = hexcal.simulate(actual, hexcal.random_poses(nominal, 20, seed=9), method="m1", noise="none")
    v = hexcal.validate(nominal, cal.robot, held_out)
    after = v["targets_reidentified"]
    assert after["leg_rms_after_mm"] < 1e-6 < after["leg_rms_before_mm"]


def test_plan_returns_reachable_distinct_poses():
    r = hexcal.Robot.example()
    p = hexcal.plan(r, "m1", 16, candidates=600, seed=2)
    assert p.shape == (16, 6)
    assert len({tuple(row) for row in p}) == 16
    assert np.isfinite(r.ik(p)).all()


def test_plan_criterion_i_lowers_the_predicted_mean_error():
    r = hexcal.Robot.example()
    d = hexcal.plan(r, "m1", 20, candidates=2000)
    i = hexcal.plan(r, "m1", 20, candidates=2000, criterion="i", grid=3)
    mean = lambda p: hexcal.predict(r, "m1", p, grid=3)["summary"]["position_mm"]["mean"]
    assert mean(i) < 0.9 * mean(d)
    with pytest.raises(hexcal.HexcalError, match=r'criterion: expected "d", "i" or "g", found "x"'):
        hexcal.plan(r, "m1", 20, candidates=500, criterion="x")


# --- errors: the CLI's one-line messages, as exceptions ---------------------------------


def test_unreachable_pose_names_its_row():
    r = hexcal.Robot.example()
    poses = hexcal.random_poses(r, 5, seed=1)
    poses[3, 2] = 5000.0
    with pytest.raises(hexcal.HexcalError, match=r"^row 3: pose not reachable: leg \d: stroke"):
        r.ik(poses)
    legs = r.ik(poses, errors="nan")
    assert np.isnan(legs[3]).all() and np.isfinite(legs[[0, 1, 2, 4]]).all()
    assert isinstance(hexcal.HexcalError("x"), ValueError)


def test_fk_failure_names_its_row():
    r = hexcal.Robot.example()
    legs = r.ik(hexcal.random_poses(r, 4, seed=1))
    legs[2] = [1e6, 1.0, 1.0, 1e6, 1.0, 1.0]
    with pytest.raises(hexcal.HexcalError, match=r"^row 2: forward kinematics failed"):
        r.fk(legs)
    out = r.fk(legs, errors="nan")
    assert np.isnan(out[2]).all() and np.isfinite(out[[0, 1, 3]]).all()


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda r: r.ik(np.zeros((3, 5))), r"poses: expected an array of shape \(N, 6\)"),
        (lambda r: r.fk(np.zeros((3, 7))), r"legs: expected an array of shape \(N, 6\)"),
        (lambda r: r.ik(np.zeros((1, 6)), errors="ignore"), r'errors: expected "raise" or "nan"'),
        (lambda r: hexcal.calibrate(r, {"L1": [1.0]}, method="m9"), r"^method: unknown method 'm9'"),
        (lambda r: hexcal.calibrate(r, {"L1": [1.0, 2.0]}), r"the file lacks L2,L3"),
        (lambda r: hexcal.calibrate(r, 42), r"data: expected a measurement file path"),
        (lambda r: hexcal.calibrate(r, "/nonexistent/data.csv"), r"/nonexistent/data.csv"),
        (lambda r: hexcal.calibrate(r, {"L1": [1.0]}, loss="l1"), r'loss: expected "huber" or "cauchy"'),
        (lambda r: hexcal.calibrate(r, {"L1": [1.0]}, units="inch"), r"units: expected mm, cm or m"),
        (lambda r: r.with_params({"a9.x": 1.0}), r"unknown parameter 'a9.x'"),
        (lambda r: hexcal.Robot.from_toml("format = 3"), r"<robot>"),
    ],
)
def test_errors_are_hexcal_errors(call, message):
    with pytest.raises(hexcal.HexcalError, match=message):
        call(hexcal.Robot.example())


def test_unknown_parameter_pattern_is_the_cli_message(cell):
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    with pytest.raises(hexcal.HexcalError, match=r"^--free: 'nope\*' matches no parameter name"):
        hexcal.calibrate(nominal, cell / "data.csv", free=["nope*"])


def test_too_few_poses_is_an_error_saying_how_many_more():
    r = hexcal.Robot.example()
    data = hexcal.simulate(r, hexcal.random_poses(r, 7, seed=1), method="m1", noise="none")
    with pytest.raises(hexcal.HexcalError, match=r"add at least \d+ more pose"):
        hexcal.calibrate(r, data, method="m1")


def test_data_in_metres_read_as_mm_is_untrusted(cell):
    pd = pytest.importorskip("pandas")
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    frame = pd.read_csv(cell / "data.csv", comment="#")
    for c in ("x", "y", "z"):
        frame[c] = frame[c] / 1000.0
    with pytest.warns(hexcal.HexcalWarning):
        cal = hexcal.calibrate(nominal, frame, method="m1")
    assert cal.status == "untrusted"
    assert any("units" in w for w in cal.warnings)
    # Declared, the same frame is right.
    ok = hexcal.calibrate(nominal, frame, method="m1", units="m")
    assert ok.status == "trusted"


def test_fk_releases_the_gil():
    """While FK runs in another thread, this thread keeps running Python:
    counting in a loop it gets at least a quarter of the counts it gets
    alone in the same time (a held GIL would stop it for the whole call:
    about none)."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("needs two cores")
    r = hexcal.Robot.example()
    legs = r.ik(hexcal.random_poses(r, 2_000, seed=1))
    legs = np.tile(legs, (100, 1))  # 200,000 rows
    r.fk(legs[:1000], threads=1)

    def count_while(thread: threading.Thread) -> int:
        n = 0
        thread.start()
        while thread.is_alive():
            n += 1
        return n

    t = time.perf_counter()
    during = count_while(threading.Thread(target=lambda: r.fk(legs, threads=1)))
    elapsed = time.perf_counter() - t
    alone = count_while(threading.Thread(target=time.sleep, args=(elapsed,)))
    assert during >= 0.25 * alone, (during, alone, elapsed)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_runs_parallel_work():
    """A child forked after parallel work (as multiprocessing's fork start
    method does) runs parallel FK itself and gets the parent's result. A
    thread pool kept across calls would leave the child waiting on threads
    it does not have (a child has only the forking thread)."""
    r = hexcal.Robot.example()
    legs = r.ik(hexcal.random_poses(r, 20_000, seed=3))  # three chunks
    want = r.fk(legs, threads=2)  # parallel work in the parent
    with warnings.catch_warnings():
        # Python 3.12 warns that fork in a threaded process may deadlock.
        warnings.simplefilter("ignore", DeprecationWarning)
        pid = os.fork()
    if pid == 0:
        code = 1
        try:
            code = 0 if np.array_equal(r.fk(legs, threads=2), want) else 2
        finally:
            os._exit(code)
    deadline = time.monotonic() + 60
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, 9)
            os.waitpid(pid, 0)
            pytest.fail("the forked child waited 60 s on its parent's threads")
        time.sleep(0.02)
    assert os.waitstatus_to_exitcode(status) == 0


def test_readme_example_runs():
    """The README's "From Python" example, as written."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## From Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    lines = [l for l in code.splitlines() if l.strip()]
    assert len(lines) <= 15, len(lines)
    exec(compile(code, "README.md", "exec"), {})


def test_file_errors_are_os_errors_and_hexcal_errors(tmp_path):
    missing = tmp_path / "missing.toml"
    with pytest.raises(FileNotFoundError) as e:
        hexcal.Robot.load(missing)
    assert isinstance(e.value, hexcal.HexcalError)
    assert isinstance(e.value, hexcal.HexcalFileNotFoundError)
    assert e.value.errno == 2 and e.value.filename == str(missing)
    # A folder where a file is expected: an OSError, not "not found".
    with pytest.raises(OSError) as e:
        hexcal.Robot.load(tmp_path)
    assert isinstance(e.value, hexcal.HexcalOSError)
    assert not isinstance(e.value, FileNotFoundError)
    # Content errors stay HexcalError (a ValueError) naming the place.
    bad = tmp_path / "bad.toml"
    bad.write_text("format = 1\n")
    with pytest.raises(hexcal.HexcalError) as e:
        hexcal.Robot.load(bad)
    assert not isinstance(e.value, OSError)
    assert "bad.toml:1" in str(e.value)
    with pytest.raises(FileNotFoundError):
        hexcal.calibrate(hexcal.Robot.example(), tmp_path / "none.csv", method="m1")


def test_a_tracker_campaign_through_python(tmp_path):
    """examples/tracker's campaign: the design file and method from the
    command line (Python has no new-robot), then plan, join, calibrate and
    validate in Python, each equal to the command line or within the
    tracker's noise."""
    ex = ROOT / "examples" / "tracker"
    method = ex / "tracker.toml"
    r = run_cli("new-robot", "--name", "tracker cell", "--base-radius", "155", "--platform-radius", "95",
                "--base-half-angle", "10", "--platform-half-angle", "50", "--home-height", "520",
                "--stroke", "430", "690", "--points", "80,0,30; -40,69.3,25; -40,-69.3,40",
                "--out", "design.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    design = hexcal.Robot.load(tmp_path / "design.toml")
    poses = hexcal.plan(design, method, 30, seed=1)
    r = run_cli("plan", "--robot", "design.toml", "--method", method, "--count", "30", "--seed", "1",
                "--out", "plan.csv", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = [l for l in (tmp_path / "plan.csv").read_text().splitlines() if not l.startswith("#")]
    cli_poses = np.array([[float(v) for v in l.split(",")] for l in rows[1:]])
    assert np.abs(poses - cli_poses).max() < 1e-5
    text = hexcal.join(ex / "session-legs.csv", ex / "session-points.csv", out=tmp_path / "session.csv",
                       robot=design)
    r = run_cli("join", "--legs", ex / "session-legs.csv", "--points", ex / "session-points.csv",
                "--robot", "design.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert text == r.stdout == (tmp_path / "session.csv").read_text()
    hexcal.join(ex / "held-legs.csv", ex / "held-points.csv", out=tmp_path / "held.csv", robot=design)
    cal = hexcal.calibrate(design, tmp_path / "session.csv", method=str(method))
    assert cal.status == "trusted"
    assert 0.5 < cal.s2 < 2.0
    v = hexcal.validate(design, cal.robot, tmp_path / "held.csv", reidentify_targets=False, method=method)
    after = v["carried_over"]["stats_after"]["all_points_mm"]
    for axis in "xyz":
        assert 0.008 < after[axis]["rms"] < 0.04
    assert len(v["carried_over"]["stats_after"]["iso9283"]) == 12
    with pytest.raises(hexcal.HexcalError, match="no sighting of p2"):
        lines = (ex / "session-points.csv").read_text().splitlines()
        (tmp_path / "gap.csv").write_text("\n".join(l for l in lines if not l.startswith("105;p2")) + "\n")
        hexcal.join(ex / "session-legs.csv", tmp_path / "gap.csv")


def test_predict_equals_the_cli_report(tmp_path):
    """hexcal.predict returns the report `hexcal predict --report` writes."""
    for args in (["example-robot", "--out", "r.toml"],
                 ["poses", "--robot", "r.toml", "--count", "30", "--seed", "5", "--out", "p.csv"],
                 ["predict", "--robot", "r.toml", "--method", "m1", "--poses", "p.csv", "--grid", "3",
                  "--report", "p.json"]):
        r = run_cli(*args, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    rows = [l for l in (tmp_path / "p.csv").read_text().splitlines() if not l.startswith("#")]
    poses = np.array([[float(v) for v in l.split(",")] for l in rows[1:]])
    got = hexcal.predict(hexcal.Robot.load(tmp_path / "r.toml"), "m1", poses, grid=3)
    want = json.loads((tmp_path / "p.json").read_text())
    assert len(got["points"]) == 27
    for a, b in zip(got["points"], want["points"]):
        assert abs(a["position_mm"] - b["position_mm"]) <= 1e-9 * b["position_mm"]
    assert got["summary"]["position_mm"]["max"] == pytest.approx(want["summary"]["position_mm"]["max"], rel=1e-9)


def test_observe_equals_the_cli_report(tmp_path):
    """hexcal.observe returns the report `hexcal observe --report` writes,
    with drawn configurations and on a data file; M-II with free gains has
    no scale (rank 71 of 72, issue 31's case)."""
    for args in (["example-robot", "--out", "r.toml"],
                 ["observe", "--robot", "r.toml", "--method", "m2", "--free", "gain*", "--report", "o.json"],
                 ["poses", "--robot", "r.toml", "--count", "20", "--seed", "4", "--out", "p.csv"],
                 ["simulate", "--robot", "r.toml", "--poses", "p.csv", "--seed", "5", "--method", "m1",
                  "--out", "d.csv"],
                 ["observe", "--robot", "r.toml", "--method", "m1", "--data", "d.csv", "--report", "d.json"]):
        r = run_cli(*args, cwd=tmp_path)
        assert r.returncode in (0, 4), r.stderr
    robot = hexcal.Robot.load(tmp_path / "r.toml")
    drawn = hexcal.observe(robot, "m2", free=["gain*"])
    assert drawn == json.loads((tmp_path / "o.json").read_text())
    assert (drawn["rank"], drawn["parameters"]) == (71, 72)
    assert len(drawn["not_identifiable"]) == 1
    on_data = hexcal.observe(robot, "m1", data=tmp_path / "d.csv")
    assert on_data == json.loads((tmp_path / "d.json").read_text())
    assert (on_data["rank"], on_data["parameters"]) == (42, 42)
    with pytest.raises(hexcal.HexcalError, match="weights: expected"):
        hexcal.observe(robot, "m1", weights="Paper")


def _from_report(report):
    """The Calibration fields as the JSON report states them."""
    warnings = []
    for w in report["warnings"]:
        text = w["message"]
        if w.get("likely_causes"):
            text += " (likely causes: " + "; ".join(str(c) for c in w["likely_causes"]) + ")"
        warnings.append(text)
    return {
        "params": {p["name"]: p["value"] for p in report["parameters"]},
        "std": {p["name"]: p["std"] for p in report["parameters"] if p["param_status"] == "identified"},
        "rank": report["rank"],
        "s2": report["s2"],
        "status": report["verdict"],
        "run_id": report["run_id"],
        "notes": report["notes"],
        "warnings": warnings,
    }


def test_calibration_fields_are_typed_and_equal_the_report(cell):
    """Calibration's fields come from the result itself, not from its
    report, and equal what the report says: on a trusted run, on one with
    notes (legs 10 mm off the file) and on an untrusted one (metres read
    as mm), whose warnings name their likely causes."""
    pd = pytest.importorskip("pandas")
    nominal = hexcal.Robot.load(cell / "nominal.toml")
    frame = pd.read_csv(cell / "data.csv", comment="#")
    far = nominal.with_params({f"l{i}": nominal.params[f"l{i}"] + 10.0 for i in range(1, 7)})
    metres = frame.copy()
    for c in ("x", "y", "z"):
        metres[c] = metres[c] / 1000.0
    seen = set()
    for robot, data in ((nominal, frame), (far, frame), (nominal, metres)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cal = hexcal.calibrate(robot, data, method="m1")
        want = _from_report(cal.report())
        got = {k: getattr(cal, k) for k in want}
        assert got == want
        assert isinstance(cal.rank, int) and isinstance(cal.s2, float)
        seen.add((cal.status, bool(cal.notes), bool(cal.warnings)))
    assert any(s[0] == "untrusted" and s[2] for s in seen), seen
    assert any(s[0] == "trusted" and s[1] for s in seen), seen


def test_fk_all_gives_every_mode_with_home_first():
    """The example robot at home: 16 real solutions in mirror pairs (as
    many det_sign -1 as +1), home first and Newton's, 12 complex roots, 12
    paths at infinity, certified; a pose away from home is among its row's."""
    r = hexcal.Robot.example()
    home = r.home[None, :]
    away = np.array([[30.0, -20.0, 610.0, 2.0, -1.5, 1.0]])
    legs = r.ik(np.vstack([home, away]))
    rows = r.fk_all(legs)
    assert len(rows) == 2
    for row, pose in zip(rows, [home[0], away[0]]):
        assert (row["real"], row["complex"], row["at_infinity"]) == (16, 12, 12)
        assert row["certified"] is True
        assert row["poses"].shape == (16, 6)
        assert row["newton"].count(True) == 1 and row["newton"][0] is True
        assert row["det_sign"].count(-1) == 8 and row["det_sign"][0] == 1
        assert np.allclose(row["poses"][0], pose, atol=1e-6)
