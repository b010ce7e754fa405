"""`htnexec run --live` in a real terminal: tmux runs it, capture-pane reads the screen."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HTNEXEC = Path(sys.executable).with_name("htnexec")

pytestmark = [
    pytest.mark.terminal,
    pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed"),
]


def tmux(sock: str, *args: str) -> str:
    return subprocess.run(["tmux", "-L", sock, *args], capture_output=True, text=True,
                          timeout=30).stdout


def test_run_live_draws_the_tree_in_a_terminal_and_ends():
    sock = f"htnexec-test-{uuid.uuid4().hex[:8]}"  # a private server: nobody else's tmux
    cmd = (
        f"cd {ROOT} && env -u NO_COLOR SLOW_CELL_STEPS=6 SLOW_CELL_STEP=0.05 {HTNEXEC} run tasks"
        " --task 'store(b1)' --task 'store(b2)'"
        " --backend tests.htnexec.slow_cell:primitives --live --clock wall;"
        " echo EXIT=$?; sleep 60"
    )
    env = {**os.environ, "TERM": "xterm-256color"}
    subprocess.run(["tmux", "-L", sock, "new-session", "-d", "-s", "live", "-x", "160",
                    "-y", "50", cmd], check=True, env=env, timeout=30)
    try:
        seen_running = ""
        screen = ""
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            screen = tmux(sock, "capture-pane", "-p", "-t", "live")
            # a frame counts once it is drawn whole (the legend is its last line):
            # capture-pane can read the terminal halfway through a redraw
            whole = "○ abstract  ● concrete" in screen
            if whole and "running" in screen and "waiting for arm" in screen and not seen_running:
                seen_running = screen
            if "EXIT=" in screen:
                break
            time.sleep(0.1)
        assert "EXIT=0" in screen, screen
        # mid-run: Fig. 3's tree with a running and a waiting motion, side panels, legend
        assert seen_running, screen
        assert "○ store(b1)" in seen_running and "● kr60_" in seen_running
        assert "waiting for arm (held by kr60_" in seen_running
        assert "resources" in seen_running
        # the end: the final frame stays, every node blue, then the summary lines
        assert "store(b1): accomplished" in screen and "store(b2): accomplished" in screen
        assert "kr60_release(b2)  accomplished" in screen
        colours = tmux(sock, "capture-pane", "-p", "-e", "-t", "live")
        assert "\x1b[" in colours  # a real terminal gets colours
    finally:
        subprocess.run(["tmux", "-L", sock, "kill-server"], capture_output=True, timeout=30)
