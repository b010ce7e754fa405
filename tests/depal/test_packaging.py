"""Installed as a library, not from a checkout: the wheel runs the main job from an empty folder.

The wheel is built offline from a copy of the sources (``pyproject.toml``, ``README.md``,
``src/``: the checkout gets no ``build/``) with the setuptools of the test extra and no
build isolation, then installed with ``--no-deps`` into a fresh virtual environment. The
dependencies come from this environment through a ``.pth`` file listing its site-packages
folders: they are appended to the fresh ``sys.path`` and the ``.pth`` files inside them are
not run, so the editable install of this checkout does not come along (checked: ``depal``
and ``htnexec`` are imported from the fresh environment).
"""

from __future__ import annotations

import os
import shutil
import site
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT = 300


def _dependency_dirs() -> list[str]:
    """This environment's site-packages and the folders under them on ``sys.path`` (cmeel's
    prefix, where Pinocchio is): not the checkout's ``src/`` that the editable install adds."""
    roots = [os.path.realpath(p) for p in site.getsitepackages()]
    return [p for p in dict.fromkeys(sys.path)
            if p and any(os.path.realpath(p) == r or os.path.realpath(p).startswith(r + os.sep)
                         for r in roots)]


def _clean_env() -> dict[str, str]:
    drop = {"PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV", "DEPAL_TASKS"}
    return {k: v for k, v in os.environ.items() if k not in drop}


def _run(argv: list[str | Path], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(a) for a in argv], cwd=cwd, env=_clean_env(), text=True,
                          capture_output=True, timeout=TIMEOUT)


def _ok(argv: list[str | Path], cwd: Path) -> str:
    done = _run(argv, cwd)
    assert done.returncode == 0, (
        f"{' '.join(map(str, argv))} exited {done.returncode}\n"
        f"stdout:\n{done.stdout}\nstderr:\n{done.stderr}")
    return done.stdout


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh virtual environment with the wheel installed; returns its folder."""
    try:
        setuptools = int(version("setuptools").split(".")[0])
    except (PackageNotFoundError, ValueError):
        setuptools = 0
    if setuptools < 77:  # not imported here: importing it patches distutils for the session
        pytest.skip("building the wheel offline needs the test extra's setuptools>=77")
    base = tmp_path_factory.mktemp("packaging")
    sources = base / "sources"
    sources.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, sources / name)
    shutil.copytree(ROOT / "src", sources / "src",
                    ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    wheels = base / "wheels"
    _ok([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
         "--no-index", "-w", wheels, sources], base)
    (wheel,) = wheels.glob("htnexec-*.whl")

    venv = base / "venv"
    _ok([sys.executable, "-m", "venv", "--without-pip", venv], base)
    python = venv / "bin" / "python"
    # install before the .pth exists: pip then sees no other htnexec to replace
    _ok([sys.executable, "-m", "pip", "--python", python, "install", "-q", "--no-deps",
         "--no-index", wheel], base)
    purelib = _ok([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                  base).strip()
    (Path(purelib) / "_parent_dependencies.pth").write_text(
        "\n".join(_dependency_dirs()) + "\n", encoding="utf-8")
    return venv


@pytest.fixture
def empty(tmp_path: Path) -> Path:
    folder = tmp_path / "empty"
    folder.mkdir()
    return folder


def test_the_packages_are_imported_from_the_fresh_environment(fresh: Path, empty: Path) -> None:
    out = _ok([fresh / "bin" / "python", "-c",
               "import depal, htnexec, pinocchio, pybullet, ompl\n"
               "print(depal.__file__); print(htnexec.__file__)"], empty)
    for line in out.splitlines():
        assert Path(line).resolve().is_relative_to(fresh.resolve()), out


def test_depal_paths_name_the_packaged_files(fresh: Path, empty: Path) -> None:
    for what, files in (("tasks", {"store.schema", "select_box.schema", "depalletize.schema"}),
                        ("robots", {"cell.json", "kr60.urdf"}),
                        ("data", {"products.json", "case2.json"})):
        folder = Path(_ok([fresh / "bin" / "depal", "paths", what], empty).strip())
        assert folder.resolve().is_relative_to(fresh.resolve()), folder
        assert files <= {f.name for f in folder.iterdir()}, what
    listing = _ok([fresh / "bin" / "depal", "paths"], empty)
    assert [line.split()[0] for line in listing.splitlines()] == ["tasks", "robots", "data"]


def test_depal_run_from_an_empty_folder(fresh: Path, empty: Path) -> None:
    out = _ok([fresh / "bin" / "depal", "run", "--boxes", "2"], empty)
    assert "stored 2 of 2 boxes" in out
    assert list(empty.iterdir()) == []  # the run writes nothing where it is started


def test_htnexec_checks_the_packaged_tasks(fresh: Path, empty: Path) -> None:
    tasks = _ok([fresh / "bin" / "depal", "paths", "tasks"], empty).strip()
    _ok([fresh / "bin" / "htnexec", "check", tasks], empty)
