"""Unpickling of the Rust-backed objects: each pickles as the call that made it."""

from typing import Any, Optional, Tuple


def call(maker: Any, method: Optional[str], args: Tuple[Any, ...]) -> Any:
    """``maker(*args)``, or ``maker.method(*args)`` when ``method`` is given."""
    return maker(*args) if method is None else getattr(maker, method)(*args)
