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


@pytest.fixture
def disk(tmp_path, request):
    """A small tmpfs of the test's own (``size`` by indirect parametrization, 16m by default),
    ``read_only()`` to remount it so, and ``fill()`` / ``free()`` to fill it to the last byte with
    a file and delete that file again (mounting needs root, as CI runs)."""
    import subprocess
    import types

    mnt = tmp_path / "disk"
    mnt.mkdir()
    size = getattr(request, "param", "16m")
    if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True).returncode:
        pytest.skip("mounting a tmpfs needs root (CI runs as root)")
    filler = mnt / "filler"

    def fill() -> None:
        with open(filler, "ab", buffering=0) as f:
            for _ in range(100_000):  # 4 KiB at a time: the last page too; bounded
                try:
                    f.write(b"\0" * 4096)
                except OSError:
                    return
        raise AssertionError(f"{mnt} never filled up")

    try:
        yield types.SimpleNamespace(path=mnt, read_only=lambda: subprocess.run(
            ["mount", "-o", "remount,ro", str(mnt)], check=True), fill=fill, free=lambda: filler.unlink())
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)
