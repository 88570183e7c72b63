"""Throwaway: bench.grasp_speed with the cloth made cheaper (no bending springs, a 1.5x coarser mesh, both)."""
import sys
import pybullet
from pybullet_utils.bullet_client import BulletClient
variant = sys.argv[1]
CALLS = []
if variant in ("nobend", "both"):
    def _no_bending(self, *a, **k):  # a class attribute wins over BulletClient.__getattr__
        k["useBendingSprings"] = 0
        CALLS.append(1)
        return pybullet.loadSoftBody(*a, physicsClientId=self._client, **k)
    BulletClient.loadSoftBody = _no_bending
if variant in ("coarse", "both"):
    import sim.garments as garments
    _mesh = garments.mesh_outline
    garments.mesh_outline = lambda outline, spacing: _mesh(outline, spacing * 1.5)
from bench.grasp_speed import main
rc = main(["--out", f"/tmp/s35/speed_{variant}.json"])
print("patched loadSoftBody calls:", len(CALLS))
sys.exit(rc)
