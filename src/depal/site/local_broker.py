"""A real Mosquitto broker on a loopback port, for tests and for trying a site on one machine.

:class:`LocalBroker` starts Debian's ``mosquitto`` (``apt-get install mosquitto``) with
its own configuration and persistence folder, on a free port of 127.0.0.1; :meth:`stop`
and :meth:`start` again keep the port and the persisted sessions, which is a broker
restart as a site sees one. No depal code needs it: the cells and ``depal request`` talk
to whatever broker the site runs.
"""

from __future__ import annotations

import getpass
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path
from types import TracebackType

__all__ = ["LocalBroker", "find_mosquitto"]

SEARCHED = ("/usr/sbin/mosquitto", "/usr/local/sbin/mosquitto", "/opt/homebrew/sbin/mosquitto")


def find_mosquitto() -> str | None:
    """The ``mosquitto`` program (on PATH or where Debian puts it, /usr/sbin), or None."""
    found = shutil.which("mosquitto")
    if found:
        return found
    return next((p for p in SEARCHED if Path(p).is_file()), None)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LocalBroker:
    """``with LocalBroker() as broker: … broker.address …`` — ``"127.0.0.1:PORT"``."""

    def __init__(self, program: str | None = None, port: int | None = None) -> None:
        found = program or find_mosquitto()
        if found is None:
            raise FileNotFoundError("mosquitto is not installed (Debian: apt-get install "
                                    "mosquitto)")
        self.program = found
        self.port = port or _free_port()
        self._dir = Path(tempfile.mkdtemp(prefix="depal-mosquitto-"))
        self.config = self._dir / "mosquitto.conf"
        self.log = self._dir / "mosquitto.log"
        self.config.write_text(
            f"listener {self.port} 127.0.0.1\n"
            "allow_anonymous true\n"
            "persistence true\n"
            f"persistence_location {self._dir}/\n"
            "autosave_interval 1\n"
            # run as whoever started it: as root mosquitto would otherwise switch to the
            # user 'mosquitto', who may not write the persistence folder
            f"user {getpass.getuser()}\n"
            "max_queued_messages 100000\n",
            encoding="utf-8")
        self._process: subprocess.Popen[bytes] | None = None

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    @property
    def running(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def start(self, timeout: float = 10.0) -> LocalBroker:
        """Start (or start again) and wait until the port accepts connections."""
        if self.running:
            return self
        with self.log.open("ab") as log:
            self._process = subprocess.Popen([self.program, "-c", str(self.config)],
                                             stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._process.poll() is not None:
                raise RuntimeError(f"mosquitto exited ({self._process.returncode}): "
                                   + self.log.read_text(errors="replace")[-500:])
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return self
            except OSError:
                time.sleep(0.02)
        self.stop()
        raise RuntimeError(f"mosquitto did not listen on {self.address} within {timeout:g} s")

    def stop(self) -> None:
        """Stop as an administrator would (SIGTERM: the broker saves its sessions)."""
        if self._process is not None:
            self._process.terminate()
            try:
                self._process.wait(10)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._process = None

    def close(self) -> None:
        self.stop()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> LocalBroker:
        return self.start()

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
