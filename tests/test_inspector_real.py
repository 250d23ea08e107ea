"""The inspector in the real thing: JupyterLab in headless Chromium, and a Tk window under Xvfb.

(a) JupyterLab is started on localhost with a notebook that calls ``flatland.inspect``;
    headless Chromium (selenium) runs its cells, clicks a pixel of the combined strip on
    the ipympl canvas, and the test checks that the inspector's pixel changed (a cell
    prints it), that the canvas's pixel table changed, that the kernel goes idle
    after the click and stays idle (the server's ``/api/kernels`` execution state and
    last activity: a figure redrawing without end, as RadioButtons' blitting did under
    ipympl, shows as activity), and that the canvas the browser shows — blitted panels
    sent as diff frames — is the figure drawn whole by Agg.
(b) A real TkAgg window under Xvfb is clicked with xdotool; the test checks the pixel
    changed and compares a screenshot of the window's canvas with the figure rendered
    by Agg.

Marked ``browser`` (and ``slow``, so that the README's test command leaves them out);
``.ci/run`` installs Chromium, chromedriver, Xvfb and xdotool and runs them with
``-m browser``.  Where a piece is missing they skip, saying which.
"""

import json
import os
import shutil
import socket
import subprocess
import sys
import textwrap
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.browser]

ROOT = Path(__file__).resolve().parents[1]


def _env(**extra):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    env.pop("MPLBACKEND", None)
    env.update(extra)
    return env


def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _need(*programs, modules=()):
    for p in programs:
        if shutil.which(p) is None:
            pytest.skip(f"{p} is not installed (apt-get install {p}; .ci/run does)")
    for m in modules:
        try:
            __import__(m)
        except ImportError:
            pytest.skip(f"python module {m} is missing (pip install \"flatland[notebook]\" selenium)")


# --- (a) JupyterLab + ipympl in headless Chromium ----------------------------------------------

NOTEBOOK_CELLS = [
    "%matplotlib widget",
    "import flatland\nins = flatland.inspect('cornell', length=2, spp=64, pixel=10)",
    "print('READY', ins.state.pixel)",
    "x, y = ins.strip_point(90)\nW, H = ins.fig.canvas.get_width_height(physical=True)\nprint('POINT', x, y, W, H)",
    "print('PIXEL', ins.state.pixel, ins.state.technique, ins.state.done)",
    "ins.save(WHOLE)\nprint('SAVED', ins.blits, ins.fast_frames, *ins.fig.canvas.get_width_height(physical=True))",
]


def _notebook(path):
    cells = [c.replace("WHOLE", repr(str(path.parent / "whole.png"))) for c in NOTEBOOK_CELLS]
    nb = {"cells": [{"cell_type": "code", "metadata": {}, "source": c, "outputs": [],
                     "execution_count": None} for c in cells],
          "metadata": {"kernelspec": {"name": "python3", "display_name": "Python 3",
                                      "language": "python"}},
          "nbformat": 4, "nbformat_minor": 5}
    path.write_text(json.dumps(nb))


def _quiet(port, token, seconds, within=120):
    """Wait until the kernel has been idle, with no message at all, for ``seconds``; the
    time its last activity ended.  Fails if that does not happen ``within`` seconds."""
    t0 = time.time()
    last, since = None, time.time()
    while time.time() - t0 < within:
        k = _api(port, token, "kernels")[0]
        if k["last_activity"] != last or k["execution_state"] != "idle":
            last, since = k["last_activity"], time.time()
        elif time.time() - since >= seconds:
            return since
        time.sleep(0.1)
    pytest.fail(f"the kernel was never quiet for {seconds} s in {within} s: a redraw loop?")


def _api(port, token, what):
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/{what}?token={token}", timeout=10) as r:
        return json.loads(r.read())


def test_jupyterlab_click_changes_the_pixel_and_the_kernel_goes_idle(tmp_path):
    _need("chromium", "chromedriver", modules=("selenium", "jupyterlab", "ipympl"))
    from selenium import webdriver
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    _notebook(tmp_path / "inspect.ipynb")
    port, token = _free_port(), "flatlandtest"
    lab = subprocess.Popen([sys.executable, "-m", "jupyter", "lab", "--no-browser", f"--port={port}",
                            "--ServerApp.ip=127.0.0.1", f"--IdentityProvider.token={token}",
                            f"--ServerApp.root_dir={tmp_path}", "--allow-root"],
                           env=_env(JUPYTER_CONFIG_DIR=str(tmp_path / "cfg")),
                           stdout=subprocess.DEVNULL, stderr=open(tmp_path / "lab.log", "w"))
    driver = None
    try:
        for _ in range(120):
            try:
                _api(port, token, "status")
                break
            except OSError:
                time.sleep(0.5)
        else:
            pytest.fail("JupyterLab did not start: " + (tmp_path / "lab.log").read_text()[-2000:])
        opts = webdriver.ChromeOptions()
        opts.binary_location = shutil.which("chromium")
        for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1500,1400",
                  "--disable-dev-shm-usage"):
            opts.add_argument(a)
        driver = webdriver.Chrome(service=webdriver.ChromeService(shutil.which("chromedriver")),
                                  options=opts)
        driver.get(f"http://127.0.0.1:{port}/lab/tree/inspect.ipynb?token={token}")
        wait = WebDriverWait(driver, 180)
        wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, ".jp-Notebook .jp-Cell"))
        wait.until(lambda d: any(k["execution_state"] == "idle" for k in _api(port, token, "kernels")))

        def outputs():
            return [e.text for e in driver.find_elements(By.CSS_SELECTOR, ".jp-OutputArea-output")]

        def run_cell(i, expect=None):
            cell = driver.find_elements(By.CSS_SELECTOR, ".jp-Notebook .jp-Cell")[i]
            cell.find_element(By.CSS_SELECTOR, ".jp-InputArea-editor").click()
            ActionChains(driver).key_down(Keys.SHIFT).send_keys(Keys.ENTER).key_up(Keys.SHIFT).perform()
            if expect:
                WebDriverWait(driver, 300).until(lambda d: any(expect in t for t in outputs()))
                return next(t for t in outputs() if expect in t)

        run_cell(0)
        time.sleep(1)
        run_cell(1)
        WebDriverWait(driver, 300).until(
            lambda d: d.find_elements(By.CSS_SELECTOR, ".jupyter-matplotlib-figure canvas"))
        assert len(driver.find_elements(By.CSS_SELECTOR, ".jupyter-matplotlib-figure")) == 1, \
            "the inspector was displayed more than once"
        assert "READY 10" in run_cell(2, "READY")
        x, y, W, H = (float(v) for v in run_cell(3, "POINT").split("POINT")[1].split()[:4])
        _quiet(port, token, 2.0)             # refined and drawn: nothing more to say
        top = driver.find_elements(By.CSS_SELECTOR, ".jupyter-matplotlib-figure canvas")[-1]
        driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", top)
        time.sleep(0.5)
        size = top.size
        before = _png(top.screenshot_as_png)
        # CSS pixels from the canvas's centre (selenium 4 offsets), y down
        dx = x * size["width"] / W - size["width"] / 2
        dy = (H - y) * size["height"] / H - size["height"] / 2
        ActionChains(driver).move_to_element_with_offset(top, int(dx), int(dy)).click().perform()
        t_click = time.time()
        # the kernel goes idle, and stays idle: no redraw loop
        idle_at = None
        while time.time() - t_click < 30:
            k = _api(port, token, "kernels")[0]
            if k["execution_state"] == "idle" and time.time() - t_click > 0.3:
                idle_at = time.time()
                break
            time.sleep(0.05)
        assert idle_at is not None, "the kernel never went idle after the click"
        quiet_at = _quiet(port, token, 3.0, within=30)
        assert _api(port, token, "kernels")[0]["execution_state"] == "idle"
        after = _png(top.screenshot_as_png)
        readout = run_cell(4, "PIXEL")
        assert "PIXEL 90 None True" in readout, readout
        # the pixel table (bottom right of the canvas) shows the new pixel
        h, w = before.shape[:2]
        region = (slice(int(0.6 * h), h), slice(int(0.35 * w), w))
        assert np.abs(after[region].astype(float) - before[region]).mean() > 0.5
        # what the page shows, built from the blitted panels' diff frames, is the figure
        # drawn whole (saved by the kernel after the click)
        saved = run_cell(5, "SAVED").split("SAVED")[1].split()
        blits, fast, W, H = int(saved[0]), saved[1] == "True", int(saved[2]), int(saved[3])
        assert blits >= 1 and fast, saved
        from PIL import Image
        whole = np.asarray(Image.open(tmp_path / "whole.png").convert("RGB")).astype(float)
        assert whole.shape[:2] == (H, W) and after.shape[:2] == (H, W), (after.shape, W, H)
        diff = np.abs(after.astype(float) - whole).mean(axis=2)
        assert (diff > 8).mean() < 0.01, f"{(diff > 8).mean():.3%} of the page's pixels differ"
        print(f"\nJupyterLab: kernel idle {idle_at - t_click:.2f} s after the click, "
              f"silent from {quiet_at - t_click:.2f} s; the page differs from the whole draw "
              f"in {(diff > 8).mean():.3%} of its pixels ({blits} blits)")
        Image.fromarray(after).save(tmp_path / "page.png")
    finally:
        if driver is not None:
            driver.save_screenshot(str(tmp_path / "lab.png"))
            driver.quit()
        lab.terminate()
        try:
            lab.wait(20)
        except subprocess.TimeoutExpired:
            lab.kill()


def _png(data):
    from io import BytesIO

    from PIL import Image
    return np.asarray(Image.open(BytesIO(data)).convert("RGB"))


# --- (b) a Tk window under Xvfb ---------------------------------------------------------------

TK_SCRIPT = textwrap.dedent('''
    import json, sys, time
    from pathlib import Path
    import matplotlib
    matplotlib.use("TkAgg")
    import matplotlib.pyplot as plt
    from flatland import load_scene
    from flatland.inspector.app import Inspector
    out = Path(sys.argv[1])
    ins = Inspector(load_scene("cornell").with_camera(pixels=64), length=2, spp=32, pixel=5,
                    figsize=(12.8, 7.2), dpi=100)
    tk = ins.fig.canvas.get_tk_widget()
    state = {"phase": "wait"}

    def poll():
        if state["phase"] == "wait" and not ins.busy:
            tk.update_idletasks()
            x, y = ins.strip_point(40)
            W, H = ins.fig.canvas.get_width_height(physical=True)
            (out / "ready.json").write_text(json.dumps(dict(
                root=[tk.winfo_rootx(), tk.winfo_rooty()], size=[tk.winfo_width(), tk.winfo_height()],
                point=[x, y], figure=[W, H])))
            state["phase"] = "clicked?"
        elif state["phase"] == "clicked?" and ins.state.pixel == 40 and not ins.busy:
            ins.fig.savefig(out / "agg.png", dpi=ins.fig.dpi)
            (out / "clicked.json").write_text(json.dumps(dict(pixel=ins.state.pixel,
                                                              technique=ins.state.technique)))
            state["phase"] = "shot?"
        elif state["phase"] == "shot?" and (out / "shot.done").exists():
            plt.close("all")
            return
        tk.after(50, poll)

    tk.after(200, poll)
    plt.show()
''')


def _wait_for(path, proc, seconds=300):
    t0 = time.time()
    while not path.exists():
        if proc.poll() is not None:
            pytest.fail(f"the Tk window's process ended ({proc.returncode}): "
                        + proc.stderr.read().decode()[-3000:])
        if time.time() - t0 > seconds:
            pytest.fail(f"no {path.name} after {seconds} s")
        time.sleep(0.1)


def test_tk_window_under_xvfb_click_and_screenshot(tmp_path):
    _need("Xvfb", "xdotool", "import")
    try:
        import tkinter  # noqa: F401
    except ImportError:
        pytest.skip("tkinter is missing (apt-get install python3-tk)")
    display = f":{90 + os.getpid() % 50}"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1600x1000x24", "-dpi", "96",
                             "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    app = None
    try:
        time.sleep(1.0)
        script = tmp_path / "tk_inspector.py"
        script.write_text(TK_SCRIPT)
        app = subprocess.Popen([sys.executable, str(script), str(tmp_path)],
                               env=_env(DISPLAY=display), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        _wait_for(tmp_path / "ready.json", app)
        info = json.loads((tmp_path / "ready.json").read_text())
        (rx, ry), (x, y), (W, H) = info["root"], info["point"], info["figure"]
        W, H = info["figure"]                    # 96 dpi: one canvas pixel per screen pixel
        sx, sy = rx + x, ry + (H - y)
        env = _env(DISPLAY=display)
        subprocess.run(["xdotool", "mousemove", str(int(sx)), str(int(sy)), "click", "1"],
                       env=env, check=True, timeout=30)
        _wait_for(tmp_path / "clicked.json", app)
        clicked = json.loads((tmp_path / "clicked.json").read_text())
        assert clicked == {"pixel": 40, "technique": None}
        time.sleep(0.5)
        shot = tmp_path / "window.png"
        subprocess.run(["import", "-window", "root", "-crop", f"{W}x{H}+{rx}+{ry}", str(shot)],
                       env=env, check=True, timeout=60)
        (tmp_path / "shot.done").write_text("")
        from PIL import Image
        real = np.asarray(Image.open(shot).convert("RGB")).astype(float)
        agg = np.asarray(Image.open(tmp_path / "agg.png").convert("RGB")).astype(float)
        assert abs(real.shape[0] - agg.shape[0]) <= 1 and abs(real.shape[1] - agg.shape[1]) <= 1, \
            (real.shape, agg.shape)
        h, w = min(real.shape[0], agg.shape[0]), min(real.shape[1], agg.shape[1])
        diff = np.abs(real[:h, :w] - agg[:h, :w]).mean(axis=2)
        # the window shows what Agg draws: all but a few pixels identical
        assert (diff > 8).mean() < 0.01, f"{(diff > 8).mean():.3%} of the pixels differ"
        app.wait(60)
    finally:
        if app is not None and app.poll() is None:
            app.kill()
        xvfb.terminate()
        xvfb.wait(10)
