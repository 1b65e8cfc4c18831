"""Opens a report.html in headless Chromium through the DevTools protocol and checks it as a reader sees it.

    python browser_check.py REPORT.html SCREENSHOT.png

Checks: every image loads from the disk (complete, with a natural width), every link that points
to a file points to one that exists, no resource fails to load, the page logs no console error and throws no
exception, and the full-page screenshot is not blank (many colours, not all one). Prints one line per check
and exits 1 if any fails. Needs `websocket-client` and `Pillow`.
"""

import base64
import io
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request

import websocket
from PIL import Image


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        for directory in os.environ.get("PATH", "").split(os.pathsep):
            path = os.path.join(directory, name)
            if os.access(path, os.X_OK):
                return path
    sys.exit("no chromium on PATH")


def start_browser(profile):
    process = subprocess.Popen(
        [chromium(), "--headless=new", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--remote-debugging-port=0", f"--user-data-dir={profile}", "--window-size=1280,900", "about:blank"],
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline:
        line = process.stderr.readline()
        match = re.search(r"DevTools listening on ws://127\.0\.0\.1:(\d+)/", line)
        if match:
            return process, int(match.group(1))
    stop(process)
    sys.exit("chromium did not open its DevTools port within 60 s")


def stop(process):
    """Ends chromium and every process it started (its own process group)."""
    try:
        os.killpg(process.pid, 9)
    except ProcessLookupError:
        pass
    process.wait()


class Page:
    """One page's DevTools connection: commands by id, events collected on the way."""

    def __init__(self, port):
        request = urllib.request.Request(f"http://127.0.0.1:{port}/json/new?about:blank", method="PUT")
        target = json.load(urllib.request.urlopen(request, timeout=30))
        self.ws = websocket.create_connection(target["webSocketDebuggerUrl"], timeout=60, suppress_origin=True)
        self.next_id = 0
        self.events = []

    def send(self, method, **params):
        self.next_id += 1
        self.ws.send(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv())
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def wait_for(self, event, seconds=60):
        deadline = time.time() + seconds
        while time.time() < deadline:
            if any(e.get("method") == event for e in self.events):
                return
            self.events.append(json.loads(self.ws.recv()))
        raise RuntimeError(f"no {event} within {seconds} s")

    def evaluate(self, expression):
        result = self.send("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        return result["result"].get("value")


def main(report, screenshot):
    report = os.path.abspath(report)
    url = "file://" + urllib.parse.quote(report)
    failures = []

    def check(ok, what):
        print(("ok   " if ok else "FAIL ") + what)
        if not ok:
            failures.append(what)

    with tempfile.TemporaryDirectory(ignore_cleanup_errors=True) as profile:
        process, port = start_browser(profile)
        try:
            page = Page(port)
            for domain in ("Page", "Runtime", "Log", "Network"):
                page.send(f"{domain}.enable")
            page.send("Page.navigate", url=url)
            page.wait_for("Page.loadEventFired")
            # Let late images decode and any late script error arrive.
            page.evaluate("Promise.all(Array.from(document.images).map(i => i.decode().catch(() => null)))")
            time.sleep(0.5)
            images = page.evaluate(
                "Array.from(document.images).map(i => [i.getAttribute('src'), i.complete && i.naturalWidth > 0])")
            links = page.evaluate("Array.from(document.links).map(a => a.href)")
            metrics = page.send("Page.getLayoutMetrics")
            size = metrics["cssContentSize"]
            shot = page.send("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                             clip={"x": 0, "y": 0, "width": size["width"], "height": size["height"], "scale": 1})
            page.send("Page.navigate", url="about:blank")
        finally:
            stop(process)

    check(len(images) > 0, f"the page shows images ({len(images)})")
    broken = [src for src, loaded in images if not loaded]
    check(not broken, f"every image loads from the disk ({len(images) - len(broken)}/{len(images)}; broken: {broken})")
    files = [urllib.parse.unquote(urllib.parse.urlparse(link).path) for link in links if link.startswith("file:")]
    missing = [f for f in files if not os.path.isfile(f)]
    outside = [f for f in files if not f.startswith(os.path.dirname(report) + os.sep)]
    check(not missing and not outside,
          f"every file link resolves inside the report directory ({len(files)} links; missing: {missing}; "
          f"outside: {outside})")
    others = [link for link in links if not link.startswith("file:") and not link.startswith(url + "#")]
    check(not others, f"no link leaves the disk ({others})")
    failed = [e["params"].get("errorText", "") + " " + e["params"].get("requestId", "")
              for e in page.events if e.get("method") == "Network.loadingFailed"]
    check(not failed, f"no resource fails to load ({failed})")
    console = [e["params"]["args"][0].get("value") for e in page.events
               if e.get("method") == "Runtime.consoleAPICalled" and e["params"].get("type") in ("error", "assert")]
    logged = [e["params"]["entry"].get("text") for e in page.events
              if e.get("method") == "Log.entryAdded" and e["params"]["entry"].get("level") == "error"]
    thrown = [e["params"]["exceptionDetails"].get("text") for e in page.events
              if e.get("method") == "Runtime.exceptionThrown"]
    check(not console and not logged and not thrown,
          f"no console error or exception (console: {console}; log: {logged}; thrown: {thrown})")

    png = base64.b64decode(shot["data"])
    with open(screenshot, "wb") as out:
        out.write(png)
    image = Image.open(io.BytesIO(png)).convert("RGB")
    colours = image.getcolors(maxcolors=1 << 24) or []
    commonest = max(count for count, _ in colours) / (image.width * image.height) if colours else 1.0
    check(image.height > 900 and len(colours) > 50 and commonest < 0.97,
          f"the screenshot is not blank ({image.width}x{image.height}, {len(colours)} colours, the commonest "
          f"covers {commonest:.1%})")
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    sys.exit(main(sys.argv[1], sys.argv[2]))
