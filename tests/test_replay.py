"""``pe-mujoco replay``: the trace it records, checked against an independent replay of the
same seed through the env, and the page played in a real headless Chromium (one browser
session for the module, each page written once)."""

from __future__ import annotations

import io
import json
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pe_mujoco.commands import cli
from pe_mujoco.config import make_scenario
from pe_mujoco.evaluation.trace import record_trace
from pe_mujoco.policies import make_heuristic
from pe_mujoco.replay.browser import browser_paths

SEED, STEPS, N = 3, 40, 5
# One worker runs the module under `--dist loadgroup`: one browser, each page written once.
pytestmark = pytest.mark.xdist_group("replay")


def replay(tmp, name: str, *flags: str) -> object:
    out = tmp / name
    assert cli.main(["replay", *flags, "--seed", str(SEED), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("replay")


@pytest.fixture(scope="module")
def grid_trace(folder):
    path = replay(folder, "grid.json", "pursuit-only", "--backend", "grid", "--steps",
                  str(STEPS), "--json")
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def reference():
    """The same seed through the env by ``pe-mujoco trace``'s recorder, not the replay's."""
    scenario = make_scenario("paper")
    return record_trace(make_heuristic("pursuit-only", scenario), scenario, STEPS, SEED)


def at(flat, frame: int, count: int, width: int = 2) -> np.ndarray:
    n = count * width
    return np.asarray(flat[frame * n:(frame + 1) * n]).reshape(count, width) / 1000


def test_trace_matches_an_independent_replay(grid_trace, reference):
    m, steps = grid_trace["meta"], grid_trace["steps"]
    assert (grid_trace["format"], grid_trace["version"]) == ("pe-mujoco-replay", 1)
    T, P, E, K = m["steps"], m["n_pursuers"], m["n_evaders"], len(m["heads"])
    assert m["outcome"] == "success" and T < STEPS and m["captured"] == E
    assert len(grid_trace["frames"]["pursuers"]) == (T * N + 1) * P * 2
    assert len(steps["forces"]) == T * P * K * 2 and len(steps["seen_pursuers"]) == T * P * 12
    for t in range(T):
        np.testing.assert_array_equal(at(grid_trace["frames"]["pursuers"], t * N, P),
                                      reference["position"][t])
        np.testing.assert_array_equal(at(grid_trace["frames"]["evaders"], t * N, E),
                                      reference["evaders"][t])
        np.testing.assert_array_equal(steps["move"][t * P:(t + 1) * P], reference["action"][t])
        np.testing.assert_array_equal(steps["alive"][t * E:(t + 1) * E], reference["alive"][t])
        w = at(steps["weights"], t, P, K)
        np.testing.assert_allclose(w[:, 0], reference["alpha"][t], atol=1e-3)
    invalid, move = np.asarray(steps["invalid"]), np.asarray(steps["move"])
    assert not invalid[move == 4].any()  # staying is never refused
    # A refused move leaves the pursuer on its cell.
    cells = np.asarray(grid_trace["frames"]["pursuers"]).reshape(-1, P, 2)[::N]
    refused = invalid.reshape(T, P).astype(bool)
    assert refused.any()  # this seed has one
    np.testing.assert_array_equal(cells[1:][refused], cells[:-1][refused])
    # In between two steps a pursuer that moved is strictly between its two cells.
    frames = grid_trace["frames"]["pursuers"]
    a, b, mid = at(frames, 0, P), at(frames, N, P), at(frames, 2, P)
    moved = (a != b).any(axis=1)
    assert moved.any()
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    assert ((mid >= lo) & (mid <= hi)).all() and (mid[moved] != a[moved]).any(axis=1).all()


def test_arena_trace_is_continuous_and_on_the_cells_at_each_step(folder, grid_trace):
    path = replay(folder, "arena.json", "pursuit-only", "--backend", "mujoco", "--steps", "8",
                  "--json")
    trace = json.loads(path.read_text())
    m = trace["meta"]
    assert (m["backend"], m["conflicts"], m["frames_per_step"]) == ("mujoco", "reserve", N)
    P = m["n_pursuers"]
    arena, grid = trace["frames"]["pursuers"], grid_trace["frames"]["pursuers"]
    for t in range(m["steps"]):
        # Reserve mode: the referee decides, the bodies settle on its cells by the step end.
        np.testing.assert_allclose(at(arena, t * N, P), at(grid, t * N, P), atol=0.05)
    step = np.abs(np.diff([at(arena, f, P) for f in range(m["steps"] * N + 1)], axis=0))
    assert step.max() < 0.9  # no frame jumps a whole cell


def run_cli(capsys, *argv: str) -> str:
    try:
        code = cli.main(["replay", *argv])
    except SystemExit as stop:  # argparse's own errors
        code = stop.code
    assert code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("argv, flag", [
    (["--out", "x.html"], "POLICY|RUN"),
    (["pursuit-only", "--scenario", "nowhere", "--out", "x.html"], "--scenario"),
    (["pursuit-only", "--seed", "three", "--out", "x.html"], "--seed"),
    (["pursuit-only", "--out", "no/such/folder/x.html"], "--out"),
    (["no-such-policy", "--out", "x.html"], "POLICY|RUN"),
    (["pursuit-only", "--compare", "mujoco:nowhere", "--out", "x.html"], "--compare"),
])
def test_bad_input_names_the_flag(capsys, tmp_path, monkeypatch, argv, flag):
    monkeypatch.chdir(tmp_path)
    err = run_cli(capsys, *argv)
    assert flag in err, err
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------- in a browser
# scripts/setup.sh installs chromium in the background and removes this marker when done.
BROWSER_INSTALLING = Path(__file__).resolve().parents[1] / ".venv" / ".browser-installing"


@pytest.fixture(scope="module")
def browser_ready() -> None:
    """Wait for a background chromium install of the set-up to end (at most 5 minutes);
    skip when chromium or chromedriver is still missing."""
    deadline = time.monotonic() + 300
    while BROWSER_INSTALLING.exists() and time.monotonic() < deadline:
        time.sleep(0.5)
    if browser_paths() is None:
        pytest.skip("chromium and chromedriver are not installed")


needs_browser = pytest.mark.usefixtures("browser_ready")


@pytest.fixture(scope="module")
def browser(browser_ready):
    from pe_mujoco.replay.browser import close_browser, open_browser

    driver = open_browser()
    yield driver
    close_browser(driver)


@pytest.fixture(scope="module")
def pages(folder):
    return {"grid": replay(folder, "grid.html", "pursuit-only", "--backend", "grid",
                           "--steps", str(STEPS)),
            "sides": replay(folder, "sides.html", "pursuit-only", "--backend", "mujoco",
                            "--steps", "10", "--compare", "grid"),
            "policies": replay(folder, "policies.html", "pursuit-only", "--backend", "grid",
                               "--steps", "10", "--compare", "equal-weights")}


def load(browser, page) -> None:
    from pe_mujoco.replay.browser import open_page

    open_page(browser, page)


def scrub_to(browser, frame: int) -> None:
    """Move the scrubber as a user's drag does: its value, then its input event."""
    browser.execute_script("""
        const s = document.getElementById('scrub');
        s.value = arguments[0]; s.dispatchEvent(new Event('input'));""", frame)


@needs_browser
def test_page_loads_without_console_error_or_network_request(browser, pages):
    from pe_mujoco.replay.browser import network_requests

    for page in pages.values():
        browser.get_log("performance")
        load(browser, page)
        scrub_to(browser, 7)
        assert browser.get_log("browser") == []
        assert network_requests(browser) == []
        assert browser.execute_script(
            "return performance.getEntriesByType('resource').length") == 0
    text = pages["grid"].read_text()
    assert "http://" not in text and "https://" not in text


@needs_browser
def test_scrubbing_shows_the_env_at_that_step(browser, pages, reference):
    from selenium.webdriver.common.by import By

    load(browser, pages["grid"])
    P = reference["position"].shape[1]
    last = int(browser.execute_script("return window.replay.frames")) // N
    for t in (0, 6, 17, last - 1):
        scrub_to(browser, t * N)
        state = browser.execute_script("return window.replay.state(0)")
        assert state["step"] == t
        np.testing.assert_allclose(state["pursuers"], reference["position"][t])
        np.testing.assert_allclose(state["evaders"], reference["evaders"][t])
        np.testing.assert_allclose(np.asarray(state["weights"])[:, 0], reference["alpha"][t],
                                   atol=1e-3)
        captured = int((~reference["alive"][t]).sum())
        status = browser.find_element(By.ID, "status-0")
        assert status.get_attribute("data-step") == str(t)
        assert status.get_attribute("data-captured") == str(captured)
        assert f"captured {captured} / 2" in status.text
        assert len(state["move"]) == P
    scrub_to(browser, last * N)
    assert "success" in browser.find_element(By.ID, "status-0").text
    # The page says what it shows.
    T = int(np.flatnonzero(np.diff(reference["episode"]))[0]) + 1
    header = browser.find_element(By.ID, "meta-0").text
    for words in ("paper", "pursuit-only", f"seed {SEED}", "grid",
                  f"success, 2/2 captured in {T} steps"):
        assert words in header, header


@needs_browser
def test_clicking_a_pursuer_shows_its_weights(browser, pages, reference):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    load(browser, pages["grid"])
    t, i = 6, 3
    scrub_to(browser, t * N)
    canvas = browser.find_element(By.ID, "arena-0")
    width, height = canvas.size["width"], canvas.size["height"]
    W, H = 20, 20
    x, y = reference["position"][t, i]
    cx, cy = (x + 0.5) * width / W, (H - y - 0.5) * height / H
    ActionChains(browser).move_to_element_with_offset(canvas, int(cx - width / 2),
                                                      int(cy - height / 2)).click().perform()
    side = browser.find_element(By.ID, "side")
    assert f"pursuer {i} at step {t}" in side.text
    shown = [float(e.text) for e in side.find_elements(By.CSS_SELECTOR, "td.w")]
    expected = [reference[f"w_{h}"][t, i] for h in ("goal", "coh", "sep")]
    np.testing.assert_allclose(shown, expected, atol=1e-3)
    move = browser.find_element(By.ID, "side-move").text
    assert move == ["up", "down", "left", "right", "stay"][reference["action"][t, i]]


@needs_browser
def test_compare_drives_two_arenas_with_one_scrubber(browser, pages):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    for name in ("sides", "policies"):
        load(browser, pages[name])
        assert browser.execute_script("return window.replay.views") == 2
        body = browser.find_element(By.TAG_NAME, "body")
        for _ in range(3):
            body.send_keys(Keys.ARROW_RIGHT)
        body.send_keys(Keys.ARROW_LEFT)
        states = [browser.execute_script(f"return window.replay.state({k})") for k in (0, 1)]
        assert [s["step"] for s in states] == [2, 2]
        for k in (0, 1):
            assert browser.find_element(By.ID, f"status-{k}").get_attribute("data-step") == "2"
        browser.execute_script("""const s = document.getElementById('speed');
            s.value = '4'; s.dispatchEvent(new Event('change'));""")
        body.send_keys(" ")  # space plays; the frame moves on by itself, space stops it
        WebDriverWait(browser, 5).until(
            lambda d: d.execute_script("return window.replay.state(0).frame") > 2 * N)
        body.send_keys(" ")
        stopped = browser.execute_script("return window.replay.state(0).frame")
        time.sleep(0.1)
        assert browser.execute_script("return window.replay.state(0).frame") == stopped
        if name == "sides":  # reserve mode: the arena on the grid's cells at each step
            np.testing.assert_allclose(states[0]["pursuers"], states[1]["pursuers"], atol=0.05)
            assert "mujoco · physics default (reserve)" in browser.find_element(
                By.ID, "meta-0").text
            assert "grid" in browser.find_element(By.ID, "meta-1").text


@needs_browser
def test_screenshot_is_not_blank_and_changes_between_steps(browser, pages):
    from selenium.webdriver.common.by import By

    load(browser, pages["grid"])
    shots = []
    for t in (0, 8):
        scrub_to(browser, t * N)
        png = browser.find_element(By.ID, "arena-0").screenshot_as_png
        shots.append(np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.int16))
    browser.find_element(By.ID, "sensing").click()  # the discs of radius r_s
    png = browser.find_element(By.ID, "arena-0").screenshot_as_png
    discs = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), np.int16)
    assert (np.abs(discs - shots[1]).sum(axis=2) > 30).sum() > 50
    for shot in shots:
        assert len(np.unique(shot.reshape(-1, 3), axis=0)) > 4  # paper, grid, bodies, arrows
    assert shots[0].shape == shots[1].shape
    assert (np.abs(shots[0] - shots[1]).sum(axis=2) > 30).sum() > 50
