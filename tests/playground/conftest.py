import socket

import pytest

from app_harness import make_app  # noqa: F401  (the fixture: a real PlaygroundApp, pages without a browser)


@pytest.fixture(scope="module")
def gui():
    """A real viser server's GUI on a free loopback port, for panel tests without a browser."""
    import viser

    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    server = viser.ViserServer(host="127.0.0.1", port=port, verbose=False)
    yield server.gui
    server.stop()
