"""``uvms view RUN_DIR``: the replay page of a run folder, in the browser.

The page (``replay.html``) is self-contained, so a browser opens it as a file; :func:`view_run` serves it on
localhost only when asked (``port``: a browser that cannot open files of this machine, e.g. one on another machine
through an SSH tunnel) or when no browser could be started here. A run folder of an older uvms without a page gets
one built from its ``trajectory.csv`` and ``scene.json``, in a temporary folder (the run folder is not changed).
"""

from __future__ import annotations

import functools
import http.server
import sys
import tempfile
import webbrowser
from pathlib import Path

from uvms.errors import ConfigError
from uvms.viz.replay import REPLAY_NAME


def replay_page(run_dir: str | Path, say=print) -> Path:
    """The replay page of a run folder: its ``replay.html``, or one built from the folder in a temporary folder."""
    folder = Path(run_dir)
    if not folder.is_dir():
        raise ConfigError("RUN_DIR", f"{folder} is not a folder", "a run folder written by uvms run or uvms dock")
    page = folder / REPLAY_NAME
    if page.is_file():
        return page
    if not (folder / "trajectory.csv").is_file() or not (folder / "scene.json").is_file():
        raise ConfigError("RUN_DIR", f"{folder} holds no {REPLAY_NAME}, nor trajectory.csv and scene.json",
                          "a run folder written by uvms run or uvms dock")
    from uvms.viz.context import load_run_folder
    from uvms.viz.replay import write_replay

    traj, ctx = load_run_folder(folder)
    built = Path(tempfile.mkdtemp(prefix="uvms-view-")) / REPLAY_NAME
    write_replay(traj, built, ctx)
    say(f"uvms view: {folder} has no {REPLAY_NAME} (an older run folder): built {built} from it")
    return built


def view_run(run_dir: str | Path, *, open_browser: bool = True, port: int | None = None, say=print) -> int:
    """Open the replay page of ``run_dir`` in the browser (``open_browser``), or serve it on
    ``http://127.0.0.1:port/`` until Ctrl-C (``port``; 0 picks a free one). Returns the exit status."""
    page = replay_page(run_dir, say)
    if port is None:
        url = page.resolve().as_uri()
        if not open_browser:
            say(url)
            return 0
        if webbrowser.open(url):
            say(f"uvms view: opened {url}")
            return 0
        print("uvms view: no browser could be started here; serving the page instead", file=sys.stderr)
        port = 0
    return serve(page, port, open_browser=open_browser, say=say)


def serve(page: Path, port: int, *, open_browser: bool = True, say=print) -> int:
    """Serve the folder of ``page`` on 127.0.0.1:``port`` (localhost only) until Ctrl-C."""
    handler = functools.partial(_QuietHandler, directory=str(page.parent))
    try:
        server = http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)
    except OSError as exc:
        raise ConfigError("--port", f"cannot serve on 127.0.0.1:{port}: {exc.strerror or exc}",
                          "a free port (or 0 for any)") from None
    url = f"http://127.0.0.1:{server.server_address[1]}/{page.name}"
    say(f"uvms view: serving {url} (Ctrl-C to stop)")
    sys.stdout.flush()
    if open_browser:
        webbrowser.open(url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):
        pass
