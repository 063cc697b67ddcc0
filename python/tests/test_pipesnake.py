"""The Python bindings against the command line (the same trial, the same numbers) and their
error handling. Run by scripts/test.sh after `maturin develop`; PIPESNAKE_BIN names the
command-line binary (default: target/debug/pipesnake of this checkout)."""

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pipesnake

ROOT = Path(__file__).resolve().parents[2]
BIN = os.environ.get("PIPESNAKE_BIN", str(ROOT / "target" / "debug" / "pipesnake"))


def cli(*args):
    out = subprocess.run([BIN, *args], capture_output=True, text=True, check=True)
    return out.stdout


def test_run_gives_the_result_of_the_command_line():
    for seed, direction, controller in [(1, "up", "hybrid"), (3, "down", "admittance")]:
        r = pipesnake.run(seed=seed, direction=direction, controller=controller)
        want = json.loads(
            cli("run", "--seed", str(seed), "--direction", direction, "--controller", controller, "--json")
        )
        for key, value in want.items():
            if key == "wall_seconds":
                continue
            assert getattr(r, key) == value, key


def test_the_time_series_is_timeseries_csv(tmp_path):
    r = pipesnake.run(seed=2, set={"rack.gap_m": 0.16})
    cli("run", "--seed", "2", "--set", "rack.gap_m=0.16", "--out", str(tmp_path))
    csv = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    n = r.t.shape[0]
    assert n == csv.shape[0] and n > 100
    assert r.goal_angle.shape == (n, 24) and r.head.shape == (n, 3)
    np.testing.assert_allclose(r.t, csv["t_s"], atol=5e-4)
    # The CSV keeps 5 decimals of angles and 4 of torques.
    for j in (0, 4, 23):
        kind = "pitch" if j % 2 == 0 else "yaw"
        np.testing.assert_allclose(r.actual_angle[:, j], csv[f"j{j:02}_{kind}_actual_angle_rad"], atol=5e-5)
        np.testing.assert_allclose(r.goal_torque[:, j], csv[f"j{j:02}_{kind}_goal_torque_nm"], atol=5e-4)
    # Control rate: 100 Hz.
    assert np.allclose(np.diff(r.t), 0.01, atol=1e-6)


def test_scenes_load_with_overrides_and_bad_input_raises_with_the_message():
    s = pipesnake.load_scene(rack__gap_m=0.15, controller__ratio_r=0.3)
    assert "gap_m: 0.15" in s.to_ron() and s.joints == 24
    s.set("rack.pipes", 8)
    assert "pipes: 8" in s.to_ron()
    with pytest.raises(ValueError, match=r"rack\.gapp: unknown field"):
        pipesnake.load_scene(rack__gapp=0.1)
    with pytest.raises(ValueError, match=r"rack\.gap_m"):
        pipesnake.run(set={"rack.gap_m": -1.0})
    with pytest.raises(ValueError, match="not a finite number"):
        pipesnake.load_scene(rack__gap_m=float("nan"))
    # Overrides are checked together: an armature of 0 needs non-rotor joints, in either order.
    s = pipesnake.load_scene(servo__armature_kgm2=0.0, sim__joints="Multibody")
    assert "joints: Multibody" in s.to_ron()
    with pytest.raises(ValueError, match=r"servo\.armature_kgm2"):
        pipesnake.load_scene(servo__armature_kgm2=0.0)
    with pytest.raises(TypeError, match="rack.gap_m: expected a str, bool, int or float"):
        pipesnake.run(set={"rack.gap_m": [0.1]})
    with pytest.raises(TypeError):
        pipesnake.run(seed="one")
    with pytest.raises(ValueError, match="controller \"magic\""):
        pipesnake.run(controller="magic")
    with pytest.raises(ValueError, match=r"r 1\.5"):
        pipesnake.run(r=1.5)
    with pytest.raises(OSError, match="cannot read"):
        pipesnake.load_scene("/nonexistent/scene.ron")
    with pytest.raises(ValueError, match="seconds"):
        pipesnake.run(seconds=float("inf"))
    # The scene files of the repository load (a path as str or Path).
    assert pipesnake.load_scene(ROOT / "scenes" / "wide.ron").to_ron()
    r = pipesnake.run(scene=str(ROOT / "scenes" / "paper.ron"), seed=1, seconds=2.0)
    assert r.end_reason == "time_limit"


def threads():
    """The native threads of this process (Linux)."""
    return len(os.listdir("/proc/self/task"))


def test_a_python_controller_steps_the_sim():
    before = threads()
    sim = pipesnake.Sim(seed=1)
    first = sim.read()
    assert first["position"].shape == (24,) and sim.t == 0.0
    # The start pose: the woven weave's pitch angles, yaw joints straight (rad).
    assert np.all(np.abs(first["position"]) < 1.6)
    assert np.max(np.abs(first["position"][0::2])) > 0.1 and np.max(np.abs(first["position"][1::2])) < 0.01
    hold = first["position"].copy()
    # Hold the start pose for 1 s: a stiff position hold keeps the joints near it.
    for _ in range(100):
        p = sim.step(hold)
    assert abs(sim.t - 1.0) < 1e-9
    assert not p["ended"] and p["end_reason"] is None
    assert np.max(np.abs(p["position"] - hold)) < 0.1
    # Gravity loads the body: the servos report current.
    assert np.max(np.abs(p["torque"])) > 0.05
    # Position mode takes no torque limits; bad goals are refused before anything moves.
    with pytest.raises(ValueError, match="23 values for 24 joints"):
        sim.step(hold[:23])
    bad = hold.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"goal_position\[3\]"):
        sim.step(bad)
    with pytest.raises(ValueError, match="negative"):
        sim.step(hold, -np.ones(24))
    with pytest.raises(TypeError):
        sim.step("straight")
    with pytest.raises(ValueError, match="mode"):
        pipesnake.Sim(mode="velocity")
    assert abs(sim.t - 1.0) < 1e-9
    del sim
    assert threads() == before


def test_an_exception_in_a_stepping_loop_leaves_no_thread_running():
    before = threads()

    def loop():
        sim = pipesnake.Sim(seed=2)
        q = sim.read()["position"]
        for k in range(50):
            q = sim.step(q)["position"]
            if k == 20:
                raise RuntimeError("the Python controller failed")

    with pytest.raises(RuntimeError, match="controller failed"):
        loop()
    assert threads() == before


def test_experiment_runs_in_parallel_without_the_gil():
    ticks = []
    done = threading.Event()

    def tick():
        while not done.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.01)

    t = threading.Thread(target=tick)
    t.start()
    started = time.monotonic()
    table = pipesnake.experiment(trials=1, controllers=["hybrid", "position"], jobs=2, seed=1)
    took = time.monotonic() - started
    done.set()
    t.join()
    # The other thread kept ticking while the trials ran (the GIL was released).
    assert took > 0.2 and len(ticks) > 0.5 * took / 0.01
    assert list(table["controller"]) == ["hybrid", "hybrid", "position", "position"]
    assert list(table["direction"]) == ["up", "down", "up", "down"]
    assert table["reached_end"].dtype == np.bool_ and table["seed"].tolist() == [1, 1, 1, 1]
    # The same trial as run().
    r = pipesnake.run(seed=1, controller="position", direction="down")
    assert table["travel_m"][3] == r.travel_m and table["end_reason"][3] == r.end_reason
    with pytest.raises(ValueError, match="trials"):
        pipesnake.experiment(trials=0)


def test_sweep_returns_the_grid():
    grid = pipesnake.sweep(["rack.gap_m=0.15,0.16"], trials=1, seed=1, jobs=2)
    assert grid["point"].tolist() == [0, 1]
    assert list(grid["rack.gap_m"]) == ["0.15", "0.16"]
    assert grid["trials"].tolist() == [2, 2]
    assert np.all((grid["success_rate"] >= 0) & (grid["success_rate"] <= 1))
    with pytest.raises(ValueError, match="rack.gapp"):
        pipesnake.sweep(["rack.gapp=1,2"], trials=1)
    with pytest.raises(ValueError, match="expected FIELD=VALUES"):
        pipesnake.sweep(["rack.gap_m"], trials=1)


def test_evaluate_measures_what_the_trials_of_run_measure():
    # One evaluation on seeds 4 and 5, up and down, 3 s of climbing: its successes and mean
    # load are those of the four trials run one by one (pipesnake.run, the same scene).
    params = {"controller.ratio_r": 0.6}
    short = {"sim.time_limit_s": 3}
    e = pipesnake.evaluate(params, seeds=[4, 5], set=short, jobs=2)
    runs = [
        pipesnake.run(seed=s, direction=d, set={**short, **params})
        for d in ("up", "down")
        for s in (4, 5)
    ]
    assert e["trials"] == 4
    assert e["successes"] == sum(r.reached_end for r in runs)
    assert e["mean_load_nm"] == pytest.approx(np.mean([r.mean_load_nm for r in runs]), rel=1e-12)
    lo, hi = e["success_ci95"]
    assert 0 <= lo <= e["success_rate"] <= hi <= 1
    assert set(e["objective"]) == {"success", "load", "speed"}
    assert pipesnake.evaluate(params, seeds=[4, 5], set=short, jobs=1) == e
    with pytest.raises(ValueError, match="never reads"):
        pipesnake.evaluate(params, seeds=1, controller="position")
    with pytest.raises(ValueError, match="ratio_r"):
        pipesnake.evaluate({"controller.ratio_r": 2}, seeds=1)
    with pytest.raises(TypeError, match="seeds"):
        pipesnake.evaluate(params, seeds="many")


def test_ensemble_returns_the_table_and_the_command_lines_indices(tmp_path):
    spec = tmp_path / "spec.ron"
    spec.write_text(
        """(
    controllers: [hybrid],
    trials: 1,
    factors: [
        (field: "sim.friction", dist: Uniform(0.3, 0.9), kind: Robot, source: "a table"),
        (field: "gait.shape", dist: Choice(["Woven", "Paper"]), kind: Ours, source: "ours"),
    ],
)"""
    )
    e = pipesnake.ensemble(str(spec), samples=2, jobs=2)
    s = e["samples"]
    # 2 trajectories of 2 factors: 6 sets.
    assert s["set"].tolist() == list(range(6))
    assert set(s["gait.shape"]) <= {"Woven", "Paper"}
    assert s["hybrid_travel"].dtype == np.float64 and len(s["hybrid_travel"]) == 6
    # The same numbers as the command line's indices.csv.
    out = tmp_path / "cli"
    cli("ensemble", str(spec), "--samples", "2", "--out", str(out))
    rows = (out / "indices.csv").read_text().splitlines()[1:]
    cli_mu_star = {(r.split(",")[0], r.split(",")[1]): r.split(",")[10] for r in rows}
    for r in e["indices"]:
        want = cli_mu_star[(r["outcome"], r["factor"])]
        if want:
            assert abs(r["mu_star"] - float(want)) < 1e-5, r
    with pytest.raises(ValueError, match="not a factor"):
        pipesnake.ensemble(str(spec), only=["sim.nope"])
    with pytest.raises(ValueError, match="at least 2 trajectories"):
        pipesnake.ensemble(str(spec), samples=1)
