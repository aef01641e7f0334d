"""``fmon dashboard``: the picture's data, and the page in a real headless browser (Debian's
Chromium driven by Selenium) over a short run of the whole stack on loopback."""

from __future__ import annotations

import json
import shutil
import time
import urllib.request

import msgspec
import numpy as np
import pytest
from conftest import disc_fire

from fmon import mission
from fmon.core import messages
from fmon.groundbase.base import Watch
from fmon.groundbase.picture import NEEDS_WORLD, History, picture
from fmon.sim.full import FMON, Supervisor, free_tcp_port, start_stack

SMALL = mission.load("small")


def _state(uav: int, east: float, north: float) -> bytes:
    return messages.encode(messages.UavState(
        uav=uav, seq=1, t=1.0, east_m=east, north_m=north, alt_m=120.0, yaw_rad=0.0,
        speed_m_s=15.0, vel_east_m_s=15.0, vel_north_m_s=0.0, va_east_m=east,
        va_north_m=north + 100.0, phase_rad=0.0, mode="formation",
    ))  # fmt: skip


def test_the_picture_is_the_known_fire_and_every_uav_in_wgs84() -> None:
    watch = Watch(first=disc_fire(SMALL, 6.0))
    for k, (e, n) in enumerate([(200.0, 200.0), (800.0, 300.0)]):
        assert watch.see(f"fmon/m/state/{k}", _state(k, e, n))
    history = History()
    history.sample(SMALL, watch, 1.0)
    p = json.loads(json.dumps(picture(SMALL, "m", watch, history, 2.0)))  # JSON all through
    assert [u["uav"] for u in p["uavs"]] == [0, 1]
    lat, lon = SMALL.origin.to_geo(800.0, 300.0)
    assert (p["uavs"][1]["lat"], p["uavs"][1]["lon"]) == pytest.approx((lat, lon))
    assert p["uavs"][1]["trail"] == [pytest.approx([lat, lon])]
    assert p["uavs"][0]["heading_deg"] == pytest.approx(90.0)  # yaw 0: east
    assert len(p["fire"]) == 1
    assert len(p["augmentation"]) == 1
    fire = np.array(p["fire"][0])
    aug = np.array(p["augmentation"][0])
    assert np.ptp(aug[:, 0]) > np.ptp(fire[:, 0])  # the augmentation map rings the fire
    assert p["known_fire_cells"] == int(disc_fire(SMALL, 6.0).sum())
    assert p["true_va_coverage"] is None
    assert p["needs_world"] == list(NEEDS_WORLD)
    assert p["mission"]["sw"] == pytest.approx(list(SMALL.origin.to_geo(0.0, 0.0)))


CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")


@pytest.mark.integration
@pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="Debian's chromium and chromium-driver (.ci/run installs them)",
)
def test_the_page_shows_the_team_moving_in_a_real_browser(tmp_path) -> None:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    sup = Supervisor(tmp_path)
    driver = None
    try:
        _, _, stack = start_stack(sup, "small", "dash", 2, tmp_path / "dash.mcap", 600,
                                  "--speed", "3", gcs="off")  # fmt: skip
        agents = [sup.start(f"agent{k}", stack.agent_args(k), tier=2) for k in range(2)]
        port = free_tcp_port()
        dash = sup.start("dashboard", [
            *FMON, "dashboard", "--mission-id", "dash", "--zenoh",
            stack.zenoh, "--port", str(port), *stack.member("monitor"),
        ], tier=2)  # fmt: skip
        sup.wait_for_line(dash, "fmon dashboard: mission", 30)
        for a in agents:
            sup.wait_for_line(a, ": offboard\n", 60)
        options = webdriver.ChromeOptions()
        options.binary_location = CHROMIUM
        for arg in ("--headless=new", "--no-sandbox", "--disable-gpu",
                    "--disable-dev-shm-usage", "--window-size=1500,1000"):  # fmt: skip
            options.add_argument(arg)
        driver = webdriver.Chrome(service=Service(DRIVER), options=options)
        driver.set_page_load_timeout(30)
        driver.get(f"http://127.0.0.1:{port}/")

        # the page rebuilds its rows every second: each read is one script, so it never
        # holds an element the next refresh has replaced
        def rows() -> dict[str, tuple[float, float]]:
            found = driver.execute_script(
                "return Array.from(document.querySelectorAll('#uavs tr'))"
                ".map(r => [r.dataset.uav, r.dataset.lat, r.dataset.lon])"
            )  # fmt: skip
            return {uav: (float(lat), float(lon)) for uav, lat, lon in found}

        deadline = time.monotonic() + 30
        while len(rows()) < 2 and time.monotonic() < deadline:
            time.sleep(0.5)
        assert driver.find_element(By.ID, "uav-count").text == "2"
        first, updates = rows(), int(driver.find_element(By.TAG_NAME, "body").get_attribute(
            "data-updates"))  # fmt: skip
        time.sleep(3.0)  # 9 s of mission time: the planes have flown on, the page followed
        later = rows()
        assert set(later) == {"0", "1"}
        moved = [np.hypot(*np.subtract(later[k], first[k])) * 111_000 for k in later]
        assert min(moved) > 20.0  # metres
        assert int(driver.find_element(By.TAG_NAME, "body").get_attribute("data-updates")) >= (
            updates + 2
        )  # live at >= 1 Hz, no reload  # fmt: skip
        assert "live" in driver.find_element(By.ID, "status").text
        assert driver.find_element(By.ID, "edge-age").text.endswith(" s")
        cells = driver.execute_script(
            "return Array.from(document.querySelectorAll('#uavs tr:first-child td'))"
            ".map(td => td.innerText)"
        )  # fmt: skip
        battery, airspeed = cells[8], cells[7]  # reported by the autopilot
        assert 0 < float(battery) <= 100
        assert float(airspeed) > 5.0
        # the stack's world sim publishes the truth: its figures shown, labelled so
        assert driver.find_element(By.ID, "needs").text == ""
        assert "(world sim)" in driver.find_element(By.ID, "truth").text
        shot = tmp_path / "dashboard.png"
        assert driver.save_screenshot(str(shot))
        assert shot.stat().st_size > 20_000
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/picture.json", timeout=5) as r:
            assert json.load(r)["known_fire_cells"] > 0
        assert sup.failed() is None
    finally:
        if driver is not None:
            driver.quit()
        sup.stop_all()


def test_the_edge_age_counts_from_the_start_until_a_camera_looks() -> None:
    fire = disc_fire(SMALL, 4.0)  # 40 m: one footprint covers its edge
    watch, history = Watch(first=fire), History()
    history.sample(SMALL, watch, 10.0)  # nobody heard: the whole edge 10 s old
    assert history.series[-1]["edge_age_mean_s"] == pytest.approx(10.0)
    c = SMALL.grid.width_m / 2
    assert watch.see("fmon/m/state/0", _state(0, c, c))  # a UAV right over the fire
    history.sample(SMALL, watch, 25.0)
    assert history.series[-1]["edge_age_max_s"] == pytest.approx(0.0)
    far = messages.UavState(**{**msgspec.structs.asdict(messages.decode(
        _state(0, 100.0, 100.0), messages.UavState)), "seq": 2, "t": 26.0})  # fmt: skip
    assert watch.see("fmon/m/state/0", messages.encode(far))  # gone far from the fire
    history.sample(SMALL, watch, 40.0)
    assert history.series[-1]["edge_age_max_s"] == pytest.approx(15.0)  # last seen at 25 s


def test_a_dashboard_on_a_port_in_use_is_one_line_and_exit_1() -> None:
    import socket

    from conftest import run_fmon

    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen()
    try:
        port = busy.getsockname()[1]
        r = run_fmon(["dashboard", "--mission-id", "nobody", "--insecure", "--port", str(port)],
                     timeout=20)  # fmt: skip
    finally:
        busy.close()
    assert r.returncode == 1, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert f"cannot serve on 127.0.0.1:{port}" in lines[0]
