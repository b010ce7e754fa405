"""A test double of the depalletizing cell for the paper's store task.

Motions are generators (one step per tick, ``steps`` long) holding the arm;
messages hold the barcode reader or the network, so they can run beside a motion.
"""

from __future__ import annotations

from htnexec import primitive


def make_cell(recognised: set[str] = frozenset(), steps: int = 1, log: list[str] | None = None):
    log = log if log is not None else []

    def motion(name: str, resources: tuple[str, ...], effect):
        @primitive(name=name, resources=resources)
        def run(ctx):
            (box,) = ctx.args
            try:
                for _ in range(steps):
                    yield
                effect(ctx.world, box)
                log.append(f"{name}({box})")
            finally:
                if ctx.cancelled:
                    log.append(f"cancelled {name}({box})")

        return run

    def grasp(w, b):
        w.set(b, "taken", True)
        if b in recognised:
            w.set(b, "known", True)

    def release(w, b):
        w.set(b, "taken", False)
        w.set(b, "stored", True)

    @primitive(resources=("barcode_reader",))
    def read_barcode(ctx):
        (box,) = ctx.args
        ctx.world.set(box, "known", True)
        log.append(f"read_barcode({box})")

    @primitive(resources=("network",))
    def ask_target(ctx):
        (box,) = ctx.args
        yield
        ctx.world.set(box, "target", "trolley1/1")
        log.append(f"ask_target({box})")

    prims = [
        motion("kr60_approach", ("arm",), lambda w, b: w.set(b, "approached", True)),
        motion("kr60_grasp", ("arm", "gripper"), grasp),
        motion("kr60_to_reader", ("arm",), lambda w, b: w.set(b, "at_reader", True)),
        read_barcode,
        ask_target,
        motion("kr60_transfer", ("arm",), lambda w, b: w.set(b, "at_target", True)),
        motion("kr60_release", ("arm", "gripper"), release),
    ]
    return prims, log
