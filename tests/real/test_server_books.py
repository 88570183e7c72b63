"""The server's heartbeat books stay bounded across endless reconnections."""
from __future__ import annotations

from real.server import forget_silent_peers


def test_the_server_forgets_long_silent_peers_but_never_the_one_it_is_moving_for():
    now = 1000.0
    books = {bytes([i]): now - 120.0 for i in range(70)}  # 70 reconnections, all gone quiet
    books[b"fresh"] = now - 1.0
    kept = forget_silent_peers(books, now, keep=bytes([3]))
    assert set(kept) == {b"fresh", bytes([3])}
    few = {b"a": now - 500.0}
    assert forget_silent_peers(few, now, keep=None) == few  # small books are left alone
