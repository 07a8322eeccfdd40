"""Serving a page folder on the loopback interface, and driving it in headless Chromium.

:func:`serve` is ``shh view``'s server (http.server on 127.0.0.1 only; the page fetches its files,
which a ``file://`` page may not). :class:`Browser` opens a page in headless Chromium through
Selenium and Debian's ``chromium-driver`` (the driver of the same version as the browser), waits
for the first frame (``window.shh.ready``), and reads the canvas back: ``shh view --screenshot``
and the browser tests use it. Chromium renders WebGL2 in software (SwiftShader) where there is no GPU.
"""
from __future__ import annotations

import base64
import contextlib
import functools
import http.server
import shutil
import threading
import time
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
DRIVERS = ("chromedriver",)
READY_SECONDS = 300.0
COMMAND_SECONDS = 1800


class BrowserError(RuntimeError):
    """No browser to drive, or the page reported an error; the message says which."""


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format, *args):   # noqa: A002 (the base class's name)
        pass


def server(folder, port: int = 0) -> http.server.ThreadingHTTPServer:
    """An HTTP server of ``folder`` on 127.0.0.1:``port`` (0: any free port), not yet serving."""
    handler = functools.partial(_Quiet, directory=str(folder))
    return http.server.ThreadingHTTPServer(("127.0.0.1", port), handler)


def url_of(httpd) -> str:
    host, port = httpd.server_address[:2]
    return f"http://{host}:{port}/"


@contextlib.contextmanager
def serving(folder, port: int = 0):
    """The URL of ``folder`` served in a background thread while the block runs."""
    httpd = server(folder, port)
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield url_of(httpd)
    finally:
        httpd.shutdown()
        httpd.server_close()


def serve(folder, port: int = 0) -> None:
    """Serve ``folder`` until interrupted, printing its URL."""
    httpd = server(folder, port)
    print(f"shh view: serving {folder} at {url_of(httpd)} (Ctrl-C stops)", flush=True)
    try:
        httpd.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        httpd.server_close()


def _which(names) -> str | None:
    return next((path for path in map(shutil.which, names) if path), None)


class Browser:
    """Headless Chromium driven by Selenium; ``webgl=False`` starts it with WebGL turned off (the
    page must then say so)."""

    def __init__(self, width: int = 1280, height: int = 1024, webgl: bool = True):
        try:
            from selenium import webdriver
            from selenium.webdriver.chrome.service import Service
        except ImportError:
            raise BrowserError("selenium is not installed: pip install selenium (a test dependency of shh)") from None
        binary, driver = _which(BROWSERS), _which(DRIVERS)
        if binary is None or driver is None:
            raise BrowserError("headless Chromium needs the chromium and chromium-driver packages (Debian: "
                               "apt-get install chromium chromium-driver; `make test` installs them)")
        options = webdriver.ChromeOptions()
        options.binary_location = binary
        for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", f"--window-size={width},{height}",
                     "--force-device-scale-factor=1", "--enable-unsafe-swiftshader",
                     # software rendering of a large frame outlasts the GPU watchdog, which would end the GPU process
                     "--disable-gpu-watchdog"):
            options.add_argument(flag)
        if not webgl:
            options.add_argument("--disable-webgl")
            options.add_argument("--disable-3d-apis")
        self.driver = webdriver.Chrome(options=options, service=Service(executable_path=driver))
        # a command waits for the page's script, which is busy while a frame is drawn: software
        # rendering of a large frame takes longer than Selenium's default of 120 s
        self.driver.command_executor.client_config.timeout = COMMAND_SECONDS
        self.driver.set_script_timeout(COMMAND_SECONDS)
        self.driver.set_page_load_timeout(COMMAND_SECONDS)

    def open(self, url: str, seconds: float = READY_SECONDS) -> dict:
        """Load ``url`` and wait until the page is ready or reports an error; window.shh's state."""
        self.driver.get(url)
        return self.wait(seconds)

    def wait(self, seconds: float = READY_SECONDS) -> dict:
        """window.shh's state once the page is ready or has failed."""
        self.poll("window.shh && (window.shh.ready || window.shh.error) ? true : null", seconds, fail=False)
        return self.state()

    def state(self) -> dict:
        return self.driver.execute_script(
            "return window.shh ? {ready: window.shh.ready, error: window.shh.error, frames: window.shh.frames,"
            " grid: window.shh.grid, cells: window.shh.cells, frameMs: window.shh.frameMs} : {};") or {}

    def poll(self, expression: str, seconds: float = READY_SECONDS, fail: bool = True):
        """The value of the page's ``expression`` once it is neither null nor undefined; with ``fail``,
        a page that reports an error raises BrowserError instead."""
        deadline = time.monotonic() + seconds
        while True:
            value, error = self.driver.execute_script(f"return [{expression}, window.shh && window.shh.error];")
            if error and fail:
                raise BrowserError(f"the page failed: {error}")
            if value is not None:
                return value
            if time.monotonic() > deadline:
                raise BrowserError(f"{expression} was not set after {seconds:.0f} s")
            time.sleep(0.2)

    def run(self, script: str, *args):
        return self.driver.execute_script(script, *args)

    def text(self, element_id: str) -> str:
        return self.driver.execute_script(f"return document.getElementById({element_id!r}).textContent;")

    def canvas_png(self) -> bytes:
        """The canvas alone as PNG bytes, at its drawing buffer's size (the camera's)."""
        data = self.driver.execute_script("return document.getElementById('view').toDataURL('image/png');")
        return base64.b64decode(data.split(",", 1)[1])

    def close(self) -> None:
        self.driver.quit()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def screenshot(folder, path, grid: str | None = None, seconds: float = READY_SECONDS) -> Path:
    """Render the page in ``folder`` at the scene file's camera in headless Chromium and write the
    canvas to ``path`` (PNG, the camera's width and height); ``grid``: the grid shown (default
    the page's)."""
    query = f"?grid={grid}" if grid else ""
    with serving(folder) as url, Browser() as browser:
        state = browser.open(url + query, seconds)
        if state.get("error"):
            raise BrowserError(f"the page failed: {state['error']}")
        if grid and state.get("grid") != grid:
            raise BrowserError(f"the page has no {grid} grid (it shows {state.get('grid')})")
        data = browser.canvas_png()
    path = Path(path)
    path.write_bytes(data)
    return path
