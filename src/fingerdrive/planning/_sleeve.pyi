from typing import Any

def scan(
    points: Any,
    farthest: Any,
    boxes: Any,
    state: Any,
    anchor: int,
    start: int,
    eps: float,
    last_only: bool,
    /,
) -> int: ...
def significant_points(points: Any, eps: float, last_only: bool, out: Any, /) -> int: ...
def boxes_size(n: int, /) -> int: ...
def new_state() -> bytes: ...
