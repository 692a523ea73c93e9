"""The replay page of a real docking run, loaded in headless Chromium (Debian's ``chromium``; WebGL on SwiftShader).

The page alone is copied into an empty folder, as a run folder opened long after would be, and loaded from there.
It must load without a console error and without fetching anything but itself; its 3-D canvas must not be
blank; moving the timeline must move the vehicle (two screenshots differ where the vehicle is); the image plane
must show the four features; play must advance the time.

Skipped where no Chromium is installed, except under CI (``$CI``), where ``.ci/run`` installs it.
"""

from __future__ import annotations

import os
import shutil

import numpy as np
import pytest
from browser import Chromium, find_chromium
from scipy import ndimage

from uvms.scenarios import load_scenario, run_scenario
from uvms.viz.colors import hex_color

CHROMIUM = find_chromium()
if CHROMIUM is None and os.environ.get("CI"):
    raise RuntimeError("CI: no chromium for the browser test of the replay page "
                       "(.ci/run installs Debian's chromium)")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium on this machine (apt-get install chromium; "
                                "or set UVMS_CHROMIUM to a Chromium executable)")

T_EARLY_S, T_LATE_S = 2.0, 30.0


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The replay page of the default docking run, alone in a folder of its own."""
    folder = tmp_path_factory.mktemp("run")
    result = run_scenario(load_scenario(), folder, figures=False)
    assert result.summary["status"] == "ok"
    alone = tmp_path_factory.mktemp("months-later") / "replay.html"
    shutil.copy(folder / "replay.html", alone)
    return alone


@pytest.fixture(scope="module")
def browser(page):
    with Chromium(CHROMIUM, width=1280, height=800) as chromium:
        chromium.open(f"{page.as_uri()}?t={T_EARLY_S}", ready="window.uvmsReplay && window.uvmsReplay.ready",
                      timeout_s=60)
        chromium.evaluate(f"window.uvmsReplay.setTime({T_EARLY_S})")  # settles two frames
        yield chromium


def _crop(image, box, pad: int = 0):
    width, height = image.size
    x0, y0 = max(int(box["x0"]) - pad, 0), max(int(box["y0"]) - pad, 0)
    x1, y1 = min(int(np.ceil(box["x1"])) + pad, width), min(int(np.ceil(box["y1"])) + pad, height)
    assert x1 > x0 and y1 > y0, f"box {box} is off the page ({width}×{height})"
    return np.asarray(image.crop((x0, y0, x1, y1)), dtype=float)


def _centre(box: dict) -> np.ndarray:
    return np.array([box["x0"] + box["x1"], box["y0"] + box["y1"]]) / 2


def test_the_page_loads_alone_without_errors_or_requests(browser, page):
    assert browser.errors == [], f"console errors: {browser.errors}"
    foreign = [url for url in browser.requests if url.split("?")[0] != page.as_uri()
               and not url.startswith(("data:", "blob:", "about:"))]
    assert foreign == [], f"the page fetched more than itself: {foreign}"
    assert browser.evaluate("window.uvmsReplay.state().t") == pytest.approx(T_EARLY_S, abs=0.05)  # ?t= honoured


def test_the_3d_canvas_is_not_blank(browser):
    state = browser.evaluate("window.uvmsReplay.state()")
    view = _crop(browser.screenshot(), state["viewBox"])
    colours = len(np.unique(view.reshape(-1, 3), axis=0))
    assert view.shape[0] > 200 and view.shape[1] > 200, f"the 3-D view is only {view.shape[1]}×{view.shape[0]} px"
    assert colours > 200 and view.std() > 10.0, f"a blank canvas: {colours} colours, std {view.std():.1f}"
    assert state["vehicleBox"] is not None, "no vehicle in the view"


def test_the_timeline_moves_the_vehicle(browser):
    first_state = browser.evaluate("window.uvmsReplay.state()")
    first = browser.screenshot()
    late_frame = browser.evaluate(f"window.uvmsReplay.frameAt({T_LATE_S})")
    # as a user drags it: the slider's value, then its input event
    browser.evaluate(f"""(() => {{ const s = document.getElementById('time'); s.value = '{late_frame}';
        s.dispatchEvent(new Event('input')); return window.uvmsReplay.settle(); }})()""")
    second_state = browser.evaluate("window.uvmsReplay.state()")
    second = browser.screenshot()
    assert second_state["t"] == pytest.approx(T_LATE_S, abs=0.05)
    a, b = first_state["vehicleBox"], second_state["vehicleBox"]
    assert np.linalg.norm(_centre(a) - _centre(b)) > 20.0, f"the vehicle stayed where it was: {a} → {b}"
    for name, box in (("was", a), ("is now", b)):  # pixels that changed clearly, where the vehicle was and is
        changed = float((np.abs(_crop(first, box) - _crop(second, box)).max(axis=-1) > 40.0).mean())
        assert changed > 0.05, f"where the vehicle {name}, only {changed:.0%} of the pixels changed"
    assert browser.errors == [], f"console errors: {browser.errors}"


def test_the_image_plane_shows_four_features(browser):
    browser.evaluate(f"window.uvmsReplay.setTime({T_EARLY_S})")
    state = browser.evaluate("window.uvmsReplay.state()")
    assert state["featuresDrawn"] == 4
    image = _crop(browser.screenshot(), state["imageBox"])
    blue = np.array([int(hex_color("tab:blue")[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)
    mask = np.all(np.abs(image - blue) < 40.0, axis=-1)
    labels, n = ndimage.label(mask)
    sizes = ndimage.sum(mask, labels, range(1, n + 1))
    dots = int(np.sum(sizes >= 20))
    assert dots == 4, f"{dots} feature dots on the image plane (blob sizes {sorted(sizes.tolist())})"


def test_play_advances_the_time(browser):
    browser.evaluate(f"window.uvmsReplay.setTime({T_EARLY_S})")
    browser.evaluate("document.getElementById('play').click()")
    browser.wait_for(f"window.uvmsReplay.state().t > {T_EARLY_S + 0.2}", timeout_s=10)
    assert browser.evaluate("window.uvmsReplay.state().playing")
    browser.evaluate("document.getElementById('play').click()")
    assert not browser.evaluate("window.uvmsReplay.state().playing")
    assert browser.errors == [], f"console errors: {browser.errors}"


def test_the_image_plane_shows_the_rendered_cameras_frame_nearest_the_cursor(tmp_path):
    """A rendered camera's saved frames are in the page; the image plane shows the one nearest the cursor, under
    the features."""
    pytest.importorskip("cv2")
    folder = tmp_path / "run"
    result = run_scenario(load_scenario(None, ['camera.model="rendered"', "simulation.duration_s=3",
                                               "camera.frames_every_s=1"]), folder, figures=False)
    assert result.summary["status"] == "ok" and result.summary["camera_frames_saved"] == 3
    alone = tmp_path / "alone" / "replay.html"
    alone.parent.mkdir()
    shutil.copy(folder / "replay.html", alone)
    with Chromium(CHROMIUM, width=1280, height=800) as chromium:
        chromium.open(alone.as_uri(), ready="window.uvmsReplay && window.uvmsReplay.ready", timeout_s=60)
        for t, shown in ((0.3, 0.0), (1.4, 1.0), (1.6, 2.0), (2.9, 2.0)):
            chromium.evaluate(f"window.uvmsReplay.setTime({t})")
            chromium.wait_for(f"window.uvmsReplay.state().cameraImageTime === {shown}", timeout_s=10)
        state = chromium.evaluate("window.uvmsReplay.state()")
        image = _crop(chromium.screenshot(), state["imageBox"], pad=-3)
        # the frame: dark open water around a bright board (the empty plane is a light grey)
        assert np.median(image) < 120.0 and image.max() > 150.0, (np.median(image), image.max())
        assert state["featuresDrawn"] == 4
        assert chromium.errors == [], f"console errors: {chromium.errors}"
