"""The browser viewer in a real browser: Debian's Chromium, headless, driven
by Playwright. Loads the page of `vesseld serve --http`, screenshots it,
checks that the vessel is drawn, presses the wall with the tool (a tracked
instrument's TRANSFORM over OpenIGTLink, sent with pyigtl) and checks that
the picture changes where the wall is.

Usage: viewer_browser.py HTTP_URL IGTL_HOST IGTL_PORT OUT_DIR
Exits non-zero with the failed check; leaves the screenshots in OUT_DIR.
"""

import io
import socket
import sys
import threading
import time

import numpy as np
import pyigtl
from PIL import Image
from playwright.sync_api import sync_playwright

# The page's background, #101418.
BACKGROUND = np.array([0x10, 0x14, 0x18])

# What the machine's closed network needs of Chromium (no background
# connections, no sandbox as root), and a fresh profile.
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]


def shot(page):
    png = page.locator("#scene").screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int), png


def drawn_fraction(img):
    """Share of the canvas that is not background (the wall, the tool, the bars)."""
    return (np.abs(img - BACKGROUND).sum(axis=2) > 30).mean()


def frames_after(page, count):
    n = page.evaluate("window.vesselsim.frames")
    page.wait_for_function(f"window.vesselsim.frames >= {n + count}", timeout=60000)


def positions(page):
    return np.array(page.evaluate("Array.from(window.vesselsim.positions)")).reshape(-1, 3)


class Tracker:
    """A tracked instrument as a tracker streams it: its current pose at
    30 Hz, whether it moves or not (a tracker silent for 2 s loses the tool)."""

    def __init__(self, host, port):
        self.sock = socket.create_connection((host, port), timeout=10)
        self.pose = None
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._stream, daemon=True)
        self.thread.start()

    def move_to(self, x_mm, y_mm, z_mm):
        m = np.eye(4)
        m[:3, 3] = [x_mm, y_mm, z_mm]
        with self.lock:
            self.pose = pyigtl.TransformMessage(m, device_name="Tool").pack()
        self._send()

    def _send(self):
        with self.lock:
            if self.pose is not None:
                self.sock.sendall(self.pose)

    def _stream(self):
        while not self.stop.wait(1 / 30):
            self._send()

    def close(self):
        self.stop.set()
        self.thread.join()
        self.sock.close()


def open_page(p, url):
    """Headless Chromium on `url`: the browser, the page, and the page's
    script errors as they come."""
    browser = p.chromium.launch(executable_path="/usr/bin/chromium", headless=True,
                                args=CHROMIUM_ARGS)
    page = browser.new_page(viewport={"width": 1200, "height": 800})
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    return browser, page, errors


def main(url, igtl_host, igtl_port, out_dir):
    tracker = Tracker(igtl_host, igtl_port)
    with sync_playwright() as p:
        browser, page, errors = open_page(p, url)
        page.wait_for_function("window.vesselsim.frames > 5", timeout=60000)
        assert page.evaluate("window.vesselsim.scene.vertices") > 0
        assert page.locator("#state").inner_text() == "ENABLED", page.locator("#state").inner_text()
        # Beside the force, what the model's error is: the default scene is
        # a full model, which nothing finer checks.
        page.wait_for_function(
            "document.getElementById('model-error')?.innerText.includes('none estimated')",
            timeout=10000)

        # The tool in the lumen, touching nothing; the picture settles.
        tracker.move_to(0.0, 0.0, 15.0)
        time.sleep(1.0)
        frames_after(page, 10)
        free_img, free_png = shot(page)
        free = positions(page)
        open(f"{out_dir}/viewer_free.png", "wb").write(free_png)
        drawn = drawn_fraction(free_img)
        # The tube fills a good part of the view (it is framed to the scene).
        assert drawn > 0.05, f"only {drawn:.1%} of the canvas is drawn"

        # Pressed 0.5 mm into the wall.
        tracker.move_to(2.5, 0.0, 15.0)
        time.sleep(1.0)
        frames_after(page, 10)
        pressed_img, pressed_png = shot(page)
        pressed = positions(page)
        open(f"{out_dir}/viewer_pressed.png", "wb").write(pressed_png)
        force = page.evaluate("Math.hypot(...window.vesselsim.frame.force)")
        assert force > 0.0, "no contact force reached the page"
        # The page received the dent (m): the wall moved under the tool.
        moved = np.linalg.norm(pressed - free, axis=1).max()
        assert moved > 5e-5, f"the wall moved {moved * 1e3:.3f} mm on the page"
        # And drew it: pixels changed over more than the tool's own disc.
        changed = (np.abs(pressed_img - free_img).sum(axis=2) > 30).mean()
        assert changed > 0.01, f"only {changed:.2%} of the pixels changed"
        assert not errors, errors
        browser.close()
    tracker.close()
    print(f"ok: {drawn:.1%} of the canvas drawn, {changed:.1%} changed, wall moved {moved * 1e3:.3f} mm, |F| = {force:.3f} N")


def estimate_page(url):
    """A reduced scene's page shows its error estimate beside the force once
    its fine model has checked it: the shape's error (no tool touching)."""
    with sync_playwright() as p:
        browser, page, errors = open_page(p, url)
        page.wait_for_function(
            "document.getElementById('model-error')?.innerText.startsWith('model error: shape ±')",
            timeout=60000)
        text = page.locator("#model-error").inner_text()
        assert "NaN" not in text, text
        assert not errors, errors
        browser.close()
    print(f"ok: {text}")


if __name__ == "__main__":
    if sys.argv[1] == "--estimate":
        estimate_page(sys.argv[2])
    else:
        main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4])
