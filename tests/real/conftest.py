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


@pytest.fixture(autouse=True)
def flange_tool_frame():
    """The SDK's offline solver keeps one tool frame per process; a test that leaves one set (a driver it did not
    close) must not change the next test's kinematics."""
    yield
    try:
        from Robotic_Arm.rm_robot_interface import Algo, rm_force_type_e, rm_robot_arm_model_e
    except ImportError:
        return
    from real.drivers.realman import use_flange
    use_flange(Algo(rm_robot_arm_model_e.RM_MODEL_RM_65_E, rm_force_type_e.RM_MODEL_RM_B_E))
