"""The report as a person reads it: ``report.html`` rendered by headless Chromium.

``python -m pipeline.report.browser [REPORT] [--screenshot PNG]`` opens the report in a fresh headless Chromium
(Debian's ``chromium``; ``.ci/run`` installs it where missing), driven through the DevTools protocol on the
loopback interface, and checks that

- every embedded image decodes (``HTMLImageElement.decode()`` resolves and the image has a size),
- no console error, uncaught exception or failed load is reported,
- the headline table (the first table after ``#headline``) is visible on the first screen (1280 x 900),

and writes a screenshot of the first screen. Exit status 1 with one line per problem when a check fails.

``--dvc-plots [dvc_plots/index.html]`` checks the page of ``dvc plots show`` instead: every plot that vega-embed
draws has a canvas or SVG with a size and, for a canvas, pixels that are not all background (the page works
offline: ``.dvc/plots_offline.html``), and no console error or failed load.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

WINDOW = (1280, 900)
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--hide-scrollbars", "--mute-audio",
                  "--remote-debugging-address=127.0.0.1", "--remote-debugging-port=0",
                  f"--window-size={WINDOW[0]},{WINDOW[1]}")

_CHECK_JS = """
(async () => {
  const images = Array.from(document.images);
  const broken = [];
  for (const img of images) {
    try { await img.decode(); } catch (e) { broken.push(img.alt || img.src.slice(0, 60)); continue; }
    if (!(img.naturalWidth > 0 && img.naturalHeight > 0)) broken.push(img.alt || img.src.slice(0, 60));
  }
  const heading = document.getElementById('headline');
  let table = heading;
  while (table && table.tagName !== 'TABLE') table = table.nextElementSibling;
  let headline = null;
  if (table) {
    const r = table.getBoundingClientRect();
    const style = getComputedStyle(table);
    headline = {top: r.top, bottom: r.bottom, height: r.height, width: r.width, rows: table.rows.length,
                visible: style.visibility !== 'hidden' && style.display !== 'none'};
  }
  return {images: images.length, broken: broken, headline: headline, viewport: window.innerHeight,
          title: document.title};
})()
"""


_PLOTS_JS = """
(async () => {
  const plotted = (div) => {
    const canvas = div.querySelector('canvas');
    if (canvas && canvas.width > 0 && canvas.height > 0) {
      const data = canvas.getContext('2d').getImageData(0, 0, canvas.width, canvas.height).data;
      for (let i = 0; i < data.length; i += 4) {
        if (data[i + 3] > 0 && (data[i] < 250 || data[i + 1] < 250 || data[i + 2] < 250)) return true;
      }
      return false;
    }
    const svg = div.querySelector('svg');
    return !!svg && svg.getBoundingClientRect().width > 0 && svg.querySelectorAll('path, line, text').length > 0;
  };
  // vega-embed replaces its container's children (the script that called it included), so the number of plots
  // is counted from the page's source in Python and substituted here.
  const expected = __EXPECTED__;
  const deadline = Date.now() + 20000;
  let drawn = [];
  while (Date.now() < deadline) {
    drawn = Array.from(document.querySelectorAll('.vega-embed')).map(plotted);
    if (drawn.length >= expected && drawn.every(x => x)) break;
    await new Promise(r => setTimeout(r, 200));
  }
  return {plots: expected, embedded: drawn.length, drawn: drawn.filter(x => x).length,
          vega: typeof vega !== 'undefined', title: document.title};
})()
"""


def expected_plot_count(page: Path) -> int:
    """How many plots the page of ``dvc plots show`` asks vega-embed to draw: its ``vegaEmbed('#<id>', ...)`` calls."""
    return len(re.findall(r"vegaEmbed\(\s*['\"]#", page.read_text(errors="replace")))


def find_chromium() -> str | None:
    """The Chromium executable (``$CHROMIUM``, ``chromium``, ``chromium-browser``), or None."""
    for name in (os.environ.get("CHROMIUM"), "chromium", "chromium-browser"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


@dataclass
class BrowserResult:
    images: int = 0
    broken_images: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    headline: dict | None = None
    viewport_height: int = 0
    screenshot: Path | None = None

    def problems(self) -> list[str]:
        out = [f"image does not decode: {name}" for name in self.broken_images]
        out += [f"console: {message}" for message in self.console_errors]
        h = self.headline
        if h is None:
            out.append("no headline table after #headline")
        elif not (h["visible"] and h["height"] > 0 and h["rows"] > 1 and 0 <= h["top"] < self.viewport_height):
            out.append(f"headline table not visible on the first screen: {h}")
        if self.images == 0:
            out.append("no images in the report")
        return out


class _DevTools:
    def __init__(self, ws):
        self.ws, self.next_id, self.events = ws, 0, []

    async def call(self, method: str, **params):
        self.next_id += 1
        await self.ws.send_str(json.dumps({"id": self.next_id, "method": method, "params": params}))
        while True:
            message = json.loads((await self.ws.receive()).data)
            if message.get("id") == self.next_id:
                if "error" in message:
                    raise RuntimeError(f"DevTools {method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    async def wait_for(self, method: str, timeout_s: float):
        deadline = time.monotonic() + timeout_s
        while not any(e.get("method") == method for e in self.events):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError(f"DevTools: no {method} within {timeout_s} s")
            message = await self.ws.receive(timeout=remaining)
            self.events.append(json.loads(message.data))


def _console_errors(events: list[dict]) -> list[str]:
    errors = []
    for e in events:
        method, params = e.get("method"), e.get("params", {})
        if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in params.get("args", [])))
        elif method == "Runtime.exceptionThrown":
            details = params.get("exceptionDetails", {})
            errors.append(details.get("exception", {}).get("description") or details.get("text", "exception"))
        elif method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
            errors.append(params["entry"].get("text", ""))
    return errors


async def _drive(port: int, url: str, screenshot: Path | None, timeout_s: float, probe: str = "report",
                 expected_plots: int = 0):
    import aiohttp

    async with aiohttp.ClientSession() as session:
        async with session.put(f"http://127.0.0.1:{port}/json/new?about:blank") as response:
            target = await response.json(content_type=None)
        async with session.ws_connect(target["webSocketDebuggerUrl"], max_msg_size=0) as ws:
            tools = _DevTools(ws)
            for domain in ("Page", "Runtime", "Log"):
                await tools.call(f"{domain}.enable")
            await tools.call("Emulation.setDeviceMetricsOverride", width=WINDOW[0], height=WINDOW[1],
                             deviceScaleFactor=1, mobile=False)
            await tools.call("Page.navigate", url=url)
            await tools.wait_for("Page.loadEventFired", timeout_s)
            expression = _CHECK_JS
            if probe == "plots":
                expression = _PLOTS_JS.replace("__EXPECTED__", str(int(expected_plots)))
            checked = await tools.call("Runtime.evaluate", expression=expression, awaitPromise=True, returnByValue=True)
            if "exceptionDetails" in checked:
                raise RuntimeError(f"report check script failed: {checked['exceptionDetails']}")
            value = checked["result"]["value"]
            if probe == "plots":
                if screenshot is not None:
                    shot = await tools.call("Page.captureScreenshot", format="png")
                    screenshot.parent.mkdir(parents=True, exist_ok=True)
                    screenshot.write_bytes(base64.b64decode(shot["data"]))
                return {**value, "console_errors": _console_errors(tools.events)}
            result = BrowserResult(images=value["images"], broken_images=value["broken"],
                                   headline=value["headline"], viewport_height=value["viewport"])
            if screenshot is not None:
                shot = await tools.call("Page.captureScreenshot", format="png")
                screenshot.parent.mkdir(parents=True, exist_ok=True)
                screenshot.write_bytes(base64.b64decode(shot["data"]))
                result.screenshot = screenshot
            result.console_errors = _console_errors(tools.events)
            return result


def check_in_browser(report: Path, screenshot: Path | None = None, chromium: str | None = None,
                     timeout_s: float = 60.0, probe: str = "report"):
    """Render ``report`` in a fresh headless Chromium and run the checks of the module docstring (``probe``:
    ``report``, a :class:`BrowserResult`; ``plots``, the page of ``dvc plots show``: a dict with ``plots``,
    ``embedded``, ``drawn`` and ``console_errors``)."""
    chromium = chromium or find_chromium()
    if chromium is None:
        raise FileNotFoundError("no Chromium found (Debian: apt-get install chromium; or set CHROMIUM)")
    # Chromium's helper processes may still write to the profile for a moment after it exits.
    with tempfile.TemporaryDirectory(prefix="gla-chromium-", ignore_cleanup_errors=True) as profile:
        # Its own process group, so that the browser and its helper processes are ended together.
        process = subprocess.Popen([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "about:blank"],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                                   start_new_session=True)
        try:
            port_file = Path(profile) / "DevToolsActivePort"
            deadline = time.monotonic() + timeout_s
            while not (port_file.exists() and port_file.read_text().strip()):
                if process.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"Chromium did not start (exit status {process.poll()})")
                time.sleep(0.1)
            port = int(port_file.read_text().split()[0])
            expected = expected_plot_count(Path(report)) if probe == "plots" else 0
            return asyncio.run(_drive(port, Path(report).resolve().as_uri(), screenshot, timeout_s, probe, expected))
        finally:
            _end_group(process)


def _end_group(process: subprocess.Popen) -> None:
    """End the browser's process group (the browser and its helpers), SIGTERM first, then SIGKILL."""
    import signal

    for sig, wait_s in ((signal.SIGTERM, 10), (signal.SIGKILL, 10)):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            break
        try:
            process.wait(timeout=wait_s)
            break
        except subprocess.TimeoutExpired:
            continue


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("report", nargs="?", type=Path, default=Path("data/report/report.html"))
    parser.add_argument("--screenshot", type=Path, default=Path("data/report/report_first_screen.png"))
    parser.add_argument("--dvc-plots", action="store_true", help="check the page of `dvc plots show` instead")
    args = parser.parse_args(argv)
    if args.dvc_plots:
        page = args.report if args.report != Path("data/report/report.html") else Path("dvc_plots/index.html")
        value = check_in_browser(page, args.screenshot, probe="plots")
        problems = [f"console: {m}" for m in value["console_errors"]]
        if not value["vega"]:
            problems.append("vega did not load")
        if value["plots"] == 0 or value["drawn"] < value["plots"]:
            problems.append(f"{value['drawn']} of {value['plots']} plots drawn")
        for line in problems:
            print(f"dvc plots in Chromium: {line}", file=sys.stderr)
        print(f"dvc plots in Chromium: {value['drawn']} of {value['plots']} plots drawn, "
              f"{len(value['console_errors'])} console errors; screenshot {args.screenshot}")
        return 1 if problems else 0
    result = check_in_browser(args.report, args.screenshot)
    problems = result.problems()
    for line in problems:
        print(f"report in Chromium: {line}", file=sys.stderr)
    print(f"report in Chromium: {result.images} images decoded, {len(result.console_errors)} console errors, "
          f"headline table at {result.headline and round(result.headline['top'])} px of {result.viewport_height};"
          f" screenshot {result.screenshot}")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
