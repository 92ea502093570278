"""Lichtblick, the web app built by scripts/build_lichtblick.sh, in headless Chromium (Selenium): what a user of the
live view sees, read from the page (titles, legends, alerts, parameters, the time) and from the plots' pixels
(Chart.js draws them in a worker on an OffscreenCanvas: only a screenshot shows the curves)."""

from __future__ import annotations

import importlib.util
import io
import json
import shutil
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"
SIZES = ((1600, 1000), (1280, 800))  # the browser window (a laptop's, with the browser's own bars)


def _server_module():
    spec = importlib.util.spec_from_file_location("serve_lichtblick", ROOT / "scripts" / "serve_lichtblick.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


serve = _server_module()


def missing() -> str | None:
    """Why the viewer tests cannot run here (None: they can)."""
    if not (serve.app_dir() / "index.html").is_file():
        return f"no Lichtblick build at {serve.app_dir()} (scripts/build_lichtblick.sh)"
    for path in (CHROMIUM, CHROMEDRIVER):
        if not shutil.which(path):
            return f"no {path} (scripts/setup_viewer_browser.sh)"
    if importlib.util.find_spec("selenium") is None:
        return "no selenium in this Python (scripts/setup_viewer_browser.sh)"
    return None


def built_version() -> str:
    """The first line of the build's BUILT file: "lichtblick TAG COMMIT"."""
    return (serve.app_dir() / "BUILT").read_text().splitlines()[0]


_LEGEND_JS = """
const panel = document.querySelector(`[data-testid="panel-mouseenter-container ${arguments[0]}"]`);
if (!panel) return null;
return Array.from(panel.querySelectorAll('[data-testid="plot-legend-row-path-label"]')).map((label) => {
  const name = label.parentElement, value = name.nextElementSibling, box = name.previousElementSibling;
  const check = box && box.querySelector('.MuiCheckbox-root');
  const hasValue = value && !value.querySelector('[data-testid="delete-series"]');
  return [label.textContent, hasValue ? value.textContent : null, check ? getComputedStyle(check).color : null];
});
"""
_TIME_JS = """
const name = document.querySelector('[data-testid="text-middle-truncate"]');
const box = name && name.closest('[class*="sourceName"]');
return box ? box.lastElementChild.textContent : null;
"""
_OVERLAP_JS = """
const panel = document.querySelector(`[data-testid="panel-mouseenter-container ${arguments[0]}"]`);
const canvas = panel.querySelector('canvas'), first = panel.querySelector('[data-testid="plot-legend-row-path-label"]');
const grid = first.closest('[class*="grid"]') || first.parentElement.parentElement.parentElement;
const r = (e) => { const b = e.getBoundingClientRect(); return [b.left, b.top, b.right, b.bottom]; };
return {canvas: r(canvas), legend: r(grid), legendScroll: [grid.scrollWidth, grid.clientWidth, grid.scrollHeight,
        grid.clientHeight]};
"""


def _rgb(css: str) -> tuple[int, int, int]:
    """ "rgb(r, g, b)" -> (r, g, b)."""
    return tuple(int(float(v)) for v in css[css.index("(") + 1:css.index(")")].split(",")[:3])


class Viewer:
    """A fresh browser profile with Lichtblick connected to `ws_url` and the project's layout (layoutUrl=)."""

    def __init__(self, ws_url: str, size: tuple[int, int] = SIZES[0], layout: Path | None = None):
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self.ws_url = ws_url
        self.server = serve.Server(serve.app_dir(), layout or serve.LAYOUT)
        options = webdriver.ChromeOptions()
        options.binary_location = CHROMIUM
        for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                    "--disable-dev-shm-usage", f"--window-size={size[0]},{size[1]}", "--force-device-scale-factor=1"):
            options.add_argument(arg)
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        try:
            self.driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
        except Exception:
            self.server.close()
            raise
        self.driver.get(serve.viewer_url(self.server.base, ws_url))

    # --- waiting and reading --------------------------------------------------------------------------------------
    def wait(self, what: str, fn, timeout: float = 60.0, period: float = 0.5):
        """fn()'s first truthy value within `timeout` s, else an AssertionError naming `what`."""
        deadline, last = time.monotonic() + timeout, None
        while time.monotonic() < deadline:
            try:
                last = fn()
            except Exception as exc:  # noqa: BLE001 - the page is still being built: try again
                last = exc
            else:
                if last:
                    return last
            time.sleep(period)
        raise AssertionError(f"{what}: not within {timeout:g} s (last: {last!r})")

    def testid(self, testid: str):
        from selenium.webdriver.common.by import By

        return self.driver.find_element(By.CSS_SELECTOR, f'[data-testid="{testid}"]')

    def panel(self, panel_id: str):
        return self.testid(f"panel-mouseenter-container {panel_id}")

    def header(self, panel_id: str) -> str:
        """What the panel's toolbar shows: its title, or its own controls (a topic path, a filter)."""
        from selenium.webdriver.common.by import By

        head = self.panel(panel_id).find_element(By.CSS_SELECTOR, '[data-testid="mosaic-drag-handle"]')
        return self.driver.execute_script("return arguments[0].textContent", head)

    def legend(self, panel_id: str) -> list[tuple[str, str | None, tuple[int, int, int]]]:
        """Each legend row: (label, the value shown beside it or None, the series' line colour)."""
        rows = self.driver.execute_script(_LEGEND_JS, panel_id) or []
        return [(label, value, _rgb(color)) for label, value, color in rows]

    def legend_box(self, panel_id: str) -> dict:
        """The plot's canvas and its legend as page rectangles [left, top, right, bottom], and the legend's
        scroll sizes [scrollWidth, clientWidth, scrollHeight, clientHeight]."""
        return self.driver.execute_script(_OVERLAP_JS, panel_id)

    def curve_pixels(self, panel_id: str, colors) -> list[int]:
        """For each colour, the pixels of the panel's plot canvas within a small distance of it."""
        import numpy as np
        from PIL import Image
        from selenium.webdriver.common.by import By

        canvas = self.panel(panel_id).find_element(By.CSS_SELECTOR, "canvas")
        img = np.asarray(Image.open(io.BytesIO(canvas.screenshot_as_png)).convert("RGB"), dtype=float)
        return [int((np.linalg.norm(img - np.array(c, dtype=float), axis=2) < 40).sum()) for c in colors]

    def app_time(self) -> float | None:
        """The time the app shows beside the connection's name (seconds), if any."""
        text = self.driver.execute_script(_TIME_JS)
        try:
            return float(text)
        except (TypeError, ValueError):
            return None

    def sidebar(self, tab: str) -> str:
        """Open a tab of the left sidebar (topics, alerts, ...) and return its text."""
        from selenium.common.exceptions import NoSuchElementException

        try:
            button = self.testid(f"{tab}-left")
        except NoSuchElementException:  # the sidebar is closed (close_sidebar): the app bar's button opens it
            self.testid("left-sidebar-button").click()
            button = self.wait(f"the {tab} tab", lambda: self.testid(f"{tab}-left"), 10)
        button.click()
        time.sleep(0.5)
        return self.testid("sidebar-left").text

    def alerts(self) -> list[str]:
        """The app's alerts (its Alerts tab), one text each ([] when the tab has none)."""
        from selenium.webdriver.common.by import By

        self.sidebar("alerts")
        tab = self.testid("alerts-left")
        if not tab.text.strip().replace("Alerts", "").strip():  # the tab shows a count only while there are any
            return []
        body = self.testid("sidebar-left")
        items = body.find_elements(By.CSS_SELECTOR, ".MuiAccordion-root, li, [role='button'][aria-expanded]")
        texts = [i.text.strip() for i in items if i.text.strip()]
        return texts or [body.text]

    def close_sidebar(self) -> None:
        from selenium.common.exceptions import NoSuchElementException

        try:
            self.testid("sidebar-close-left").click()
        except NoSuchElementException:
            pass
        time.sleep(0.5)

    def set_parameter(self, name: str, value) -> None:
        """Type a new value (JSON) into the Parameters panel's field of `name` and submit it, as a user does."""
        from selenium.webdriver.common.by import By
        from selenium.webdriver.common.keys import Keys

        row = self.panel("Parameters!params").find_element(By.XPATH, f'.//tr[.//*[@title="{name}"]]')
        self.driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", row)
        field = row.find_element(By.CSS_SELECTOR, "textarea")
        field.click()
        field.send_keys(Keys.CONTROL, "a")
        field.send_keys(Keys.DELETE)
        field.send_keys(json.dumps(value))
        submit = self.wait(f"the submit button of {name}",
                           lambda: row.find_element(By.CSS_SELECTOR, '[aria-label="Submit change"]'))
        self.driver.execute_script("arguments[0].scrollIntoView({block: 'center', inline: 'center'})", submit)
        submit.click()

    def parameter(self, name: str):
        """The value the Parameters panel shows for `name` (JSON), or None."""
        from selenium.webdriver.common.by import By

        rows = self.panel("Parameters!params").find_elements(By.XPATH, f'.//tr[.//*[@title="{name}"]]')
        if not rows:
            return None
        text = rows[0].find_element(By.CSS_SELECTOR, "textarea").get_attribute("value")
        return json.loads(text) if text.strip() else None

    # --- the window -------------------------------------------------------------------------------------------------
    def resize(self, size: tuple[int, int]) -> None:
        self.driver.set_window_size(*size)
        time.sleep(2.0)  # the panels lay themselves out again, the plots redraw

    def viewport(self) -> tuple[int, int]:
        return tuple(self.driver.execute_script("return [window.innerWidth, window.innerHeight]"))

    def screenshot(self, path: Path, colors: int = 96) -> int:
        """A PNG of the page, palette-quantized (a few hundred KB at most); its size in bytes."""
        from PIL import Image

        img = Image.open(io.BytesIO(self.driver.get_screenshot_as_png())).convert("RGB")
        path.parent.mkdir(parents=True, exist_ok=True)
        img.quantize(colors=colors, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
        return path.stat().st_size

    def console_errors(self) -> list[str]:
        return [e["message"] for e in self.driver.get_log("browser") if e["level"] == "SEVERE"]

    def close(self) -> None:
        try:
            self.driver.quit()
        finally:
            self.server.close()
