"""Fixtures for the bridge tests: sim-twin servers on loopback (see twin_servers.py)."""
import pytest

from .twin_servers import TwinServer


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    server = TwinServer(tmp_path_factory.mktemp("twin")).start()
    yield server
    server.stop()


@pytest.fixture(scope="module")
def paced_twin(tmp_path_factory):
    """A twin that moves at the real arm's pace, so that a motion lasts long enough to interrupt."""
    server = TwinServer(tmp_path_factory.mktemp("paced"), realtime=True).start()
    yield server
    server.stop()
