"""The installed product, not the checkout: build the wheel, install it in a fresh virtual
environment, and from a folder that is not the repository run every lesson briefly, the
figures command and ``serve``. Catches assets looked up beside the source tree, package data
left out of the wheel, and anything an editable install hides.

The fresh environment gets the wheel alone (``--no-deps``); its dependencies are read from the
test environment's ``site-packages`` through a path file, which adds that folder to
``sys.path`` without running its own path files, so the checkout's editable install stays out.
``pip check`` then proves the wheel's declared requirements are met by the locked versions.
Installing those again from scratch would only retest pip and cost minutes.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import httpx
import pytest

from lessons import REGISTRY

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.wheel


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The ``bin`` folder of a fresh venv holding the built wheel, its dependencies borrowed."""
    work = tmp_path_factory.mktemp("wheel")
    env = _env(work)  # with the checkout on PYTHONPATH, pip would find it "already installed"
    locked = {**env, "PIP_CONSTRAINT": str(ROOT / "requirements.lock")}  # as the scripts do
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", str(ROOT), "-w",
                    str(work)], check=True, capture_output=True, timeout=300, env=locked)
    wheel = next(work.glob("cbf_lab-*.whl"))
    venv = work / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=120, env=env)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; "
                           "print(sysconfig.get_paths()['purelib'])"], check=True, text=True,
                          capture_output=True, env=env).stdout.strip()
    _borrow_site_packages(Path(site))
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--ignore-installed",
                    str(wheel)],
                   check=True, capture_output=True, timeout=300, env=locked)
    check = subprocess.run([str(python), "-m", "pip", "check"], capture_output=True, text=True,
                           env=env, timeout=120)
    assert check.returncode == 0, check.stdout + check.stderr
    return venv / "bin"


def _borrow_site_packages(site: Path) -> None:
    """Put the test environment's ``site-packages`` on the fresh venv's path (first, by name)
    with its path files (Pinocchio's ``cmeel.pth`` adds its own prefix), all but the editable
    install of the checkout."""
    ours = Path(sysconfig.get_paths()["purelib"])
    (site / "00-test-dependencies.pth").write_text(f"{ours}\n")
    for pth in ours.glob("*.pth"):
        if not pth.name.startswith("__editable__"):
            (site / pth.name).write_text(pth.read_text())


def _env(tmp: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",)}
    return {**env, "CBF_LAB_CACHE": str(tmp / "cache")}


def test_the_wheel_carries_the_assets_and_the_page_files(installed, tmp_path):
    out = subprocess.run([str(installed / "python"), "-c",
                          "import lessons, app.web, pathlib; "
                          "print(pathlib.Path(lessons.__file__).parent)"],
                         capture_output=True, text=True, check=True, cwd="/",
                         env=_env(tmp_path))
    pkg = Path(out.stdout.strip())
    assert ROOT not in pkg.parents, "the test imported the checkout, not the wheel"
    for rel in ("assets/puma560/puma560.urdf", "assets/recordings/box_carry.csv"):
        assert (pkg / rel).is_file(), rel
    assert (pkg.parent / "app" / "web" / "static" / "app.js").is_file()


@pytest.mark.parametrize("lesson_id", list(REGISTRY))
def test_every_lesson_runs_from_any_folder(installed, tmp_path, lesson_id):
    out = tmp_path / "run.csv"
    r = subprocess.run([str(installed / "cbf-lab"), "run", lesson_id, "--set", "duration=0.05",
                        "--out", str(out)], capture_output=True, text=True, cwd=tmp_path,
                       env=_env(tmp_path), timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.read_text().count("\n") > 10


def test_figures_and_serve_work_from_the_wheel(installed, tmp_path):
    # one figure proves matplotlib and the lessons' assets work from the wheel; all of them
    # are test_figures.py's (from the checkout)
    r = subprocess.run([str(installed / "cbf-lab"), "figures", "--only", "fig03_phase_plane",
                        "--out", str(tmp_path / "f")],
                       capture_output=True, text=True, cwd=tmp_path, env=_env(tmp_path),
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "f" / "index.html").is_file()
    proc = subprocess.Popen([str(installed / "cbf-lab"), "serve", "--port", "0", "--api-port",
                             "0"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp_path, env=_env(tmp_path))
    try:
        ui = api = None
        deadline = time.monotonic() + 60
        while (ui is None or api is None) and time.monotonic() < deadline:
            line = proc.stdout.readline()
            api = api or (m := re.search(r"API: (http://\S+)/docs", line)) and m.group(1)
            ui = ui or (m := re.search(r"CBF Lab running at (http://\S+)", line)) and m.group(1)
        assert ui and api, "serve did not print its addresses"
        assert "cbf-lab/app.js" in httpx.get(ui, timeout=10).text
        assert httpx.get(f"{api}/api/health", timeout=10).json()["status"] == "ok"
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(20) == 0


def test_a_class_starts_from_a_folder_with_an_app_package_of_its_own(installed, tmp_path):
    """A teacher's course folder may hold its own ``app/``: the supervisor's workers must run
    the installed CBF Lab, not import the current folder's ``app`` ("No module named
    'app.hosting'")."""
    from app.hosting import procs, proxy
    from tests.needs import missing

    if proxy.find_nginx() is None:
        missing("nginx is not installed (apt-get install nginx)")
    (tmp_path / "app").mkdir()
    (tmp_path / "app" / "__init__.py").write_text("# someone else's app\n")
    port = procs.free_port()
    log = tmp_path / "class.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([str(installed / "cbf-lab"), "serve", "--workers", "2",
                                 "--port", str(port), "--api-port", "0"], cwd=tmp_path,
                                env=_env(tmp_path), stdout=out, stderr=subprocess.STDOUT,
                                start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not procs.answers("127.0.0.1", port, "/api/health", timeout=1.0):
            assert proc.poll() is None, log.read_text()[-3000:]
            assert time.monotonic() < deadline, "the class did not start"
            time.sleep(0.3)
        assert "cbf-lab/app.js" in httpx.get(f"http://127.0.0.1:{port}/", timeout=10).text
        assert "No module named" not in log.read_text()
    finally:
        tree = procs.descendants(proc.pid)
        proc.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(30)
        procs.kill_all([proc.pid, *tree])
