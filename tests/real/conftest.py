"""Fixtures for the bridge tests: sim-twin servers on loopback (see twin_servers.py), a camera pose file."""
import numpy as np
import pytest
import yaml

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


@pytest.fixture
def extrinsics(tmp_path):
    """A camera pose file as python -m real.calibrate writes it: 1.2 m above a point 0.4 m in front of the base."""
    path = tmp_path / "extrinsics.yaml"
    T = np.eye(4)
    T[:3, 3] = [0.4, 0.0, 1.2]
    path.write_text(yaml.safe_dump({"T_base_cam": T.tolist()}))
    return str(path)
