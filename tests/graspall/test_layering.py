"""graspall/ is the brain: importing all of it pulls in neither the simulator nor the network stack."""
from __future__ import annotations

import pkgutil
import subprocess
import sys
from pathlib import Path

import graspall

REPO = Path(__file__).resolve().parents[2]


def imported_after(package, unwanted: tuple[str, ...]) -> tuple[list[str], str]:
    """Every module of ``package``, and which of ``unwanted`` a fresh interpreter holds after importing them all."""
    modules = [m.name for m in pkgutil.walk_packages(package.__path__, package.__name__ + ".")]
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            f"print(sorted(k for k in {unwanted!r} if k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    return modules, out.stdout.strip()


def test_graspall_never_imports_pybullet_or_zmq():
    modules, found = imported_after(graspall, ("pybullet", "zmq"))
    assert found == "[]", found
    assert "graspall.model.graspall_net" in modules and "graspall.train" in modules


def test_the_client_side_of_the_bridge_needs_no_simulator():
    code = ("import sys, run_real, real.client, real.protocol, real.calibrate, real.drivers.realman\n"
            "print(sorted(k for k in ('pybullet', 'sim') if k in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_adapters_need_neither_the_simulator_nor_the_network_stack():
    import adapters
    modules, found = imported_after(adapters, ("pybullet", "zmq", "sim"))
    assert found == "[]", found
    assert "adapters.train" in modules and "adapters.fda" in modules
