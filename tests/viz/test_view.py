"""``uvms view RUN_DIR``: the page's address (``--no-open``), a page built for an older run folder without one, a
clear error for a folder that is no run folder, and the page served on localhost (``--port``) until Ctrl-C."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import pytest
from helpers import interruptible_child

from uvms.cli import main
from uvms.scenarios import load_scenario, run_scenario
from uvms.viz.replay import read_replay

SRC = Path(__file__).resolve().parents[2] / "src"


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    run_scenario(load_scenario(overrides=["simulation.duration_s=2"]), out, figures=False)
    return out


def test_view_prints_the_address_of_the_page(folder, capsys):
    assert main(["view", str(folder), "--no-open"]) == 0
    assert capsys.readouterr().out.strip() == (folder / "replay.html").resolve().as_uri()


def test_an_older_run_folder_gets_a_page_built_from_it(folder, tmp_path, capsys):
    older = tmp_path / "older"
    older.mkdir()
    for name in ("trajectory.csv", "scene.json", "summary.json"):
        shutil.copy(folder / name, older / name)
    assert main(["view", str(older), "--no-open"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "has no replay.html" in out[0] and not (older / "replay.html").exists()  # the folder is left alone
    built = Path(out[-1].removeprefix("file://"))
    assert read_replay(built)["n_rows"] == read_replay(folder / "replay.html")["n_rows"]


def test_a_folder_that_is_no_run_folder_is_an_input_error(tmp_path, capsys):
    assert main(["view", str(tmp_path), "--no-open"]) == 2
    assert "RUN_DIR" in capsys.readouterr().err


def test_view_serves_the_page_on_localhost(folder):
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "uvms.cli", "view", str(folder), "--no-open", "--port", "0"],
                            stdout=subprocess.PIPE, text=True, env=env, preexec_fn=interruptible_child())
    try:
        line = proc.stdout.readline()
        assert line.startswith("uvms view: serving http://127.0.0.1:"), line
        url = line.split()[3]
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.read() == (folder / "replay.html").read_bytes()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
