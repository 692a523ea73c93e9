"""The rendered camera in the loop (uvms.sim.frames, docs/camera.md "In the loop"): frames at their own rate and
latency, missed markers bridged for camera.dropout_hold_s and the run failed after it, the frames saved, the
same seed giving the same run, and the default docking run docking through clear water.

A missed detection is made on purpose by wrapping the detector: the frames between two times lose a marker.
"""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from uvms.errors import ConfigError
from uvms.export.runfolder import RunFolder
from uvms.scenarios import load_scenario, run_docking
from uvms.scenarios.base import build

pytest.importorskip("cv2")

RENDERED = 'camera.model="rendered"'


def rendered_sim(*overrides):
    scenario = build(load_scenario(None, [RENDERED, *overrides]))
    return scenario, scenario.simulation()


def log_of(sim, *names):
    traj = sim.trajectory
    return {name: np.concatenate([b[:, 0] for b in traj.chunks([name])]) for name in names}


def drop_marker(sim, marker: int, t_from: float, t_to: float) -> None:
    """The detector misses ``marker`` in the frames captured in [t_from, t_to)."""
    frames = sim.camera.frames
    detect = frames.rendered.detect
    clock = {"t": 0.0}
    capture = frames._capture

    def timed_capture(k, t, T_wc):
        clock["t"] = t
        capture(k, t, T_wc)

    def detect_missing(image):
        d = detect(image)
        if not t_from <= clock["t"] < t_to:
            return d
        found = d.found.copy()
        found[marker] = False
        features = d.features.copy()
        features[2 * marker:2 * marker + 2] = np.nan
        centers = d.centers_px.copy()
        centers[marker] = np.nan
        return replace(d, features=features, found=found, centers_px=centers)

    frames._capture = timed_capture
    frames.rendered.detect = detect_missing


@pytest.fixture(scope="module")
def docked(tmp_path_factory):
    """The packaged docking scenario with the rendered camera in clear water (the default water), frames saved."""
    out = tmp_path_factory.mktemp("rendered_docking")
    result = run_docking(load_scenario(None, [RENDERED, "camera.frames_every_s=10"]), out, figures=False,
                         replay=False)
    return out, json.loads((out / "summary.json").read_text())


def test_the_rendered_default_run_docks_in_clear_water(docked):
    out, s = docked
    assert s["status"] == "ok" and s["docked"], s["reason"]
    assert s["camera_model"] == "rendered" and s["water"] == "clear_ocean"
    assert s["camera_frames"] == 600  # 60 s at 10 Hz
    assert s["detection_rate"] == 1.0  # 0.6–3.6 m in clear water: every marker of every frame
    assert s["detected_feature_error_rms_px"] < 1.0
    assert s["final_measured_feature_error"] < 1e-3  # the criterion, on what the vehicle measures
    # the exact projection ends within the detector's bias of p* (what the vehicle cannot see)
    assert s["final_feature_error"] < 3e-3
    assert not s["collision"] and s["min_hull_clearance_m"] > 0.0
    assert s["periods_python"] == 1  # the frames come in between compiled chunks


def test_the_saved_frames_are_listed_and_read_back(docked):
    out, s = docked
    with open(out / "camera" / "frames.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [float(r["t_s"]) for r in rows] == [0.0, 10.0, 20.0, 30.0, 40.0, 50.0]
    assert s["camera_frames_saved"] == 6
    frames = RunFolder.read(out).camera_frames
    assert [f.path.name for f in frames] == [r["file"] for r in rows]
    assert all(f.path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in frames)
    marker = json.loads((out / ".uvms-run").read_text())["files"]
    assert "camera/frames.csv" in marker and "camera/frame_00005.png" in marker


def test_frames_come_at_their_rate_after_their_latency():
    scenario, sim = rendered_sim("simulation.duration_s=1.0", "camera.rate_hz=10", "camera.latency_s=0.05")
    run = sim.run_for(1.0)
    assert run.status == "ok", run.reason
    h = sim.period_s
    log = log_of(sim, "t_s", "frame_age_s", "markers_detected", "detected_u_1", "ibvs_vx_m_s")
    k_arrival = np.round(log["t_s"] / h).astype(int)
    before = k_arrival < 5  # the first frame (t = 0) arrives at 0.05 s: until then no measurement, no twist
    assert np.all(np.isnan(log["frame_age_s"][before])) and np.all(log["ibvs_vx_m_s"][before] == 0.0)
    age = log["frame_age_s"][~before]
    assert np.all((age >= 0.05 - 1e-9) & (age <= 0.05 + 0.1 - h + 1e-9))
    assert np.all(log["markers_detected"][~before] == 4)
    u, k = log["detected_u_1"][~before], k_arrival[~before]
    changed = k[1:][np.diff(u) != 0.0]
    assert len(changed) >= 8 and np.all(changed % 10 == 5)  # a new detection only when a frame arrives


@pytest.mark.parametrize("mode", ["predict", "hold"])
def test_a_missed_marker_is_bridged_within_the_hold(mode):
    scenario, sim = rendered_sim(f'camera.dropout="{mode}"', "camera.dropout_hold_s=0.5")
    drop_marker(sim, 1, 1.0, 1.4)
    run = sim.run_for(2.0)
    assert run.status == "ok", run.reason
    log = log_of(sim, "t_s", "markers_detected", "detected_u_2", "feature_u_2", "feature_v_2")
    gap = (log["t_s"] >= 1.0) & (log["t_s"] < 1.4)
    assert np.all(log["markers_detected"][gap] == 3) and np.all(np.isnan(log["detected_u_2"][gap]))
    assert sim.camera.frames.summary()["detection_rate"] == pytest.approx(16 / 20)  # 4 of 20 frames miss it


def test_prediction_follows_the_camera_and_hold_does_not():
    """During a gap the predicted marker stays near its exact projection; the held one lags the motion."""
    errors = {}
    for mode in ("predict", "hold"):
        scenario, sim = rendered_sim(f'camera.dropout="{mode}"', "camera.dropout_hold_s=1.0")
        drop_marker(sim, 1, 2.0, 2.9)
        seen = []
        frames = sim.camera.frames
        arrive = frames._arrive

        def recording_arrive(capture, t, T_wc, camera_state, arrive=arrive, seen=seen):
            arrive(capture, t, T_wc, camera_state)
            ideal = frames.rendered.ideal_features(T_wc)
            seen.append((t, camera_state.measured[2:4] - ideal[2:4]))

        frames._arrive = recording_arrive
        run = sim.run_for(3.0)
        assert run.status == "ok", run.reason
        errors[mode] = max(np.linalg.norm(e) for t, e in seen if 2.0 < t < 2.9)
    f = 500.0  # px per normalized unit
    assert errors["predict"] * f < 1.0  # within the detector's own error
    assert errors["hold"] > 3.0 * errors["predict"]  # the vehicle moves meanwhile (some px)


def test_a_marker_missing_longer_than_the_hold_fails_the_run_with_its_reason(tmp_path):
    scenario, sim = rendered_sim("camera.dropout_hold_s=0.3")
    drop_marker(sim, 2, 1.0, 10.0)
    run = sim.run_for(3.0)
    assert run.status == "failed"
    assert "markers lost: marker 3 not detected since t = 0.900 s" in run.reason
    assert "camera.dropout_hold_s = 0.3 s" in run.reason
    assert run.t_end_s == pytest.approx(1.3, abs=0.011)  # the first frame past the hold


def test_the_compiled_and_the_python_loop_see_the_same_frames():
    runs = []
    for fast in (True, False):
        scenario, sim = rendered_sim("camera.latency_s=0.02", "camera.rate_hz=15")
        sim.run_for(0.8, fast=fast)
        runs.append(np.vstack(list(sim.trajectory.chunks(sim.columns))))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_the_same_seed_gives_the_same_frames_and_run():
    logs = []
    for seed in (3, 3, 4):
        scenario, sim = rendered_sim("simulation.duration_s=1.0", f"simulation.seed={seed}")
        sim.run_for(1.0)
        logs.append(np.vstack(list(sim.trajectory.chunks(["detected_u_1", "detected_v_3", "base_x_m"]))))
    np.testing.assert_array_equal(logs[0], logs[1])
    assert not np.array_equal(logs[0], logs[2])  # another seed, other sensor noise


def test_a_snapshot_restores_the_frames_too():
    scenario, sim = rendered_sim("camera.latency_s=0.03")
    sim.run_for(0.55)
    snap = sim.snapshot()
    sim.run_periods(60)
    first = np.vstack(list(sim.trajectory.chunks(sim.columns)))
    sim.restore(snap)
    sim.run_periods(60)
    again = np.vstack(list(sim.trajectory.chunks(sim.columns)))
    np.testing.assert_array_equal(first[-60:], again)
    sim.reset()
    sim.run_for(0.55)
    np.testing.assert_array_equal(np.vstack(list(sim.trajectory.chunks(sim.columns)))[-1], first[54])


@pytest.mark.parametrize("override, field", [
    ("camera.rate_hz=200", "camera.rate_hz"),
    ("camera.pixel_noise_px=1.0", "camera.pixel_noise_px"),
    ("dock.marker_size_m=0.2", "dock.marker_size_m"),
    ('dock.marker_dictionary="no_such_tags"', "dock.marker_dictionary"),
    ('water.preset="mud"', "water.preset"),
    ("water.veil_fraction=1.5", "water.veil_fraction"),
    ("water.scattering_per_m=[0.1, -0.2, 0.3]", "water.scattering_per_m"),
    ("camera.lamps=[{direction = [0.0, 0.0, 0.0]}]", "camera.lamps[0].direction"),
    ("camera.lamps=[{intensity = [0.1, -1.0, 0.1]}]", "camera.lamps[0].intensity"),
])
def test_bad_camera_settings_name_their_field(override, field):
    with pytest.raises(ConfigError) as info:
        build(load_scenario(None, [RENDERED, override]))
    assert info.value.field == field, str(info.value)


def test_a_rendered_camera_without_opencv_is_an_input_error(monkeypatch, capsys):
    """Without the extra ``vision``, ``uvms dock`` with the rendered camera says so in one line (exit 2)."""
    import sys

    from uvms.cli import main

    monkeypatch.setitem(sys.modules, "cv2", None)  # (import cv2 then raises ImportError)
    with pytest.raises(ConfigError, match=r'camera.model: "rendered": .*needs OpenCV.*uvms\[vision\]'):
        build(load_scenario(None, [RENDERED]))
    assert main(["dock", "--set", RENDERED, "--set", "simulation.duration_s=0.1"]) == 2
    err = capsys.readouterr().err
    assert "camera.model" in err and "Traceback" not in err


def test_the_ideal_camera_has_no_frames():
    sim = build(load_scenario()).simulation()
    assert sim.camera.frames is None and "detected_u_1" not in sim.columns
    assert "camera_frames" not in build(load_scenario()).summarize(sim.run_for(0.02))


def test_frames_missed_while_the_camera_was_off_are_not_taken_later():
    """A camera switched off (the insertion's phase) and on again takes one frame at its return, not the ones it
    missed."""
    scenario, sim = rendered_sim()
    frames, state = sim.camera.frames, sim.state
    frames.sample(0, state.q, state.camera)
    assert frames.stats.frames == 1 and frames.next_stop(1) == 10
    frames.sample(57, state.q, state.camera)  # frames 1 … 5 fell while it was off
    assert frames.stats.frames == 2 and frames.next_stop(58) == 60


def test_a_scenario_prints_its_marker_board_once(monkeypatch):
    """The config's check of the docked view and the camera share one board: the markers are printed once."""
    from uvms.scenarios import camera as scenario_camera
    from uvms.vision.board import MarkerBoard

    built = []
    real = MarkerBoard.for_station.__func__

    def counting(cls, *args, **kwargs):
        built.append(kwargs)
        return real(cls, *args, **kwargs)

    scenario_camera._board.cache_clear()
    monkeypatch.setattr(MarkerBoard, "for_station", classmethod(counting))
    scenario = build(load_scenario(None, [RENDERED]))
    assert len(built) == 1
    assert scenario.rendered_camera.board is scenario_camera.marker_board(scenario.config, scenario.station)
