"""`import htnexec` must stay light: no robotics, no rich, no matplotlib."""

import subprocess
import sys


def test_import_htnexec_pulls_no_robotics_or_display_packages():
    code = (
        "import sys, htnexec;"
        "heavy = {'pybullet', 'pinocchio', 'ompl', 'matplotlib', 'rich', 'depal', 'numpy'};"
        "print(sorted(heavy & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_public_api_is_listed():
    import htnexec

    for name in ("Repository", "Executive", "World", "primitive", "NodeState", "HtnError"):
        assert name in htnexec.__all__
