"""Screenshots of ``fps-qp view`` in headless Chromium: docs/figures/view_*.png.

Not part of ``make test``. Needs the viz extra and Debian's chromium (``apt-get install -y
chromium``); nothing is downloaded: viser serves its client from the installed package, so
the page renders offline.

    .venv/bin/python benchmarks/viewer_screenshots.py [--out docs/figures] [--runs DIR]

Each case is run with ``fps-qp run`` into a temporary folder (or read from ``--runs DIR/<case>``),
served with ``fps-qp view --port 0 --at T``, and shot through the DevTools protocol: the
page is loaded, given time to render with software WebGL, its notifications hidden (the
"software WebGL" notice), and captured at 1280x800.
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FPS_QP = [sys.executable, "-m", "fps_qp.cli"]
#: (figure name, config, fraction of the run's time the replay is shown at)
CASES = [
    ("view_case_study_1.png", "experiments/case_study_1.yaml", 0.55),
    ("view_case_study_2.png", "experiments/case_study_2.yaml", 0.55),
    ("view_panda.png", "experiments/panda_spheres.yaml", 0.6),
    ("view_ur5.png", "experiments/ur5_shelf.yaml", 0.6),
]
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--enable-unsafe-swiftshader", "--use-angle=swiftshader", "--hide-scrollbars"]


def make_run(config: str, out: Path) -> Path:
    subprocess.run([*FPS_QP, "run", config, "--out", str(out), "--quiet"], cwd=ROOT, check=False,
                   stdout=subprocess.DEVNULL)
    if not (out / "result.json").is_file():
        raise SystemExit(f"fps-qp run {config} wrote no result.json in {out}")
    return out


def run_end_time(run: Path) -> float:
    with open(run / "trajectory.csv") as fh:
        rows = fh.read().strip().splitlines()
    header = rows[0].split(",")
    return float(rows[-1].split(",")[header.index("t")])


class Browser:
    """Headless Chromium driven through the DevTools protocol (websockets' sync client)."""

    def __init__(self, width: int = 1280, height: int = 800) -> None:
        self.profile = tempfile.mkdtemp(prefix="fps-qp-chromium-")
        self.proc = subprocess.Popen(["chromium", *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}",
                                      f"--window-size={width},{height}", "--remote-debugging-port=0",
                                      "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        port = None
        for line in self.proc.stderr:
            found = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            if found:
                port = int(found.group(1))
                break
        if port is None:
            raise SystemExit("chromium did not start its DevTools endpoint")
        pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json"))
        page = next(p for p in pages if p["type"] == "page")
        from websockets.sync.client import connect

        self.ws = connect(page["webSocketDebuggerUrl"], max_size=64 * 2**20)
        self.next_id = 0
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)

    def call(self, method: str, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            reply = json.loads(self.ws.recv(timeout=120))
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def evaluate(self, expression: str):
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)["result"].get("value")

    def shot(self, url: str, out: Path, settle_s: float = 12.0) -> None:
        self.call("Page.navigate", url=url)
        deadline = time.time() + 60
        while time.time() < deadline and not self.evaluate("!!document.querySelector('canvas')"):
            time.sleep(0.5)
        time.sleep(settle_s)     # software WebGL: meshes arrive and the first frames render
        self.evaluate("document.querySelectorAll('.mantine-Notifications-root, [class*=Notifications]')"
                      ".forEach(e => e.style.display = 'none')")
        time.sleep(1.0)
        data = self.call("Page.captureScreenshot", format="png")["data"]
        out.write_bytes(base64.b64decode(data))

    def close(self) -> None:
        self.ws.close()
        self.proc.terminate()
        self.proc.wait(timeout=10)


def serve(run: Path, at: float) -> tuple[subprocess.Popen, str]:
    proc = subprocess.Popen([*FPS_QP, "view", str(run), "--port", "0", "--at", f"{at:.4f}"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:
        found = re.search(r" at (http://\S+) \(Ctrl-C", line)
        if found:
            return proc, found.group(1)
    raise SystemExit(f"fps-qp view {run} did not print its URL")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "figures"), help="where the PNGs go")
    parser.add_argument("--runs", help="read the runs from DIR/<case stem> instead of running them")
    parser.add_argument("--only", help="shoot only the figure of this name (view_panda.png)")
    parser.add_argument("--recording", metavar="PNG", help="also play case study 2's --save recording in viser's "
                                                           "static client (served from a folder) and shoot it to PNG")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix="fps-qp-view-"))
    browser = Browser()
    try:
        for name, config, fraction in CASES:
            if args.only and name != args.only:
                continue
            stem = Path(config).stem
            run = Path(args.runs) / stem if args.runs else make_run(config, work / stem)
            proc, url = serve(run, fraction * run_end_time(run))
            try:
                browser.shot(url.replace("localhost", "127.0.0.1"), out / name)
                print(f"{out / name}: {config} at {fraction:.0%} of the run ({url})")
            finally:
                proc.terminate()
                proc.wait(timeout=10)
        if args.recording:
            shoot_recording(browser, Path(args.runs) / "case_study_2" if args.runs else work / "case_study_2",
                            work / "static", Path(args.recording))
    finally:
        browser.close()
    return 0


def shoot_recording(browser: Browser, run: Path, folder: Path, out: Path) -> None:
    """``fps-qp view --save`` into a folder beside viser's built client, served by a plain
    HTTP server: what a user sends to someone without Python."""
    import shutil
    import viser

    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(Path(viser.__file__).parent / "client" / "build" / "index.html", folder / "index.html")
    subprocess.run([*FPS_QP, "view", str(run), "--port", "0", "--save", str(folder / "replay.viser")], cwd=ROOT,
                   check=True, stdout=subprocess.DEVNULL)
    server = subprocess.Popen([sys.executable, "-u", "-m", "http.server", "0", "--bind", "127.0.0.1"], cwd=folder,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = server.stdout.readline()
        port = re.search(r"port (\d+)", line).group(1)
        browser.shot(f"http://127.0.0.1:{port}/index.html?playbackPath=replay.viser", out, settle_s=6.0)
        print(f"{out}: the recording of {run} in viser's static client")
    finally:
        server.terminate()
        server.wait(timeout=10)


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
