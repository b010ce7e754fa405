"""A PyBullet client whose functions are looked up once.

``pybullet_utils``' :class:`BulletClient` binds the client id into a function on every
attribute access (a ``functools.partial`` and an ``inspect`` call each time). The planning
scene makes half a million collision checks on a full pallet, a handful of calls each:
that lookup alone was 6 % of a run's wall time. Here the bound function is kept on the
instance after its first use, so later accesses are plain attribute reads.
"""

from __future__ import annotations

from typing import Any

from pybullet_utils.bullet_client import BulletClient

__all__ = ["BoundClient"]


class BoundClient(BulletClient):  # type: ignore[misc]
    """:class:`BulletClient`, each function bound to the client once."""

    def __getattr__(self, name: str) -> Any:
        attribute = super().__getattr__(name)
        if name != "disconnect":  # disconnect marks the client closed when called
            setattr(self, name, attribute)
        return attribute
