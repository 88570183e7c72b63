"""Throwaway experiment patch (runs/s36): env S36_SWING=<speed scale> slows the swing from the carry pose to over the tub."""
import os
if os.environ.get("S36_SWING"):
    import sim.backend as _b
    _speed = float(os.environ["S36_SWING"])
    _orig_rail, _orig_move = _b.SimRobot._rail, _b.SimRobot._move
    def _rail(self, s):
        self._s36_after_rail = not self.tw.arm.pinch.empty
        return _orig_rail(self, s)
    def _move(self, q, speed_scale=None):
        if getattr(self, "_s36_after_rail", False):
            self._s36_after_rail = False
            speed_scale = _speed
        return _orig_move(self, q, speed_scale)
    _b.SimRobot._rail, _b.SimRobot._move = _rail, _move
if os.environ.get("S36_OVER"):
    import sim.backend as _b2
    _over = float(os.environ["S36_OVER"])
    _orig_lp = _b2._lowering_path
    def _lp(tub_floor, carry_height_m, *rest):
        return _orig_lp(tub_floor, _over, *rest)
    _b2._lowering_path = _lp
if os.environ.get("S36_GEO"):
    import numpy as _np
    from scipy import ndimage as _ndi
    from scipy.sparse import coo_matrix as _coo
    from scipy.sparse.csgraph import dijkstra as _dij
    import graspall.grasp as _g
    def _geo_clear(region, end_share):
        if end_share <= 0:
            return region
        labels, n = _ndi.label(region, structure=_np.ones((3, 3)))
        keep = _np.zeros_like(region, dtype=bool)
        for lab in range(1, n + 1):
            piece = labels == lab
            v, u = _np.nonzero(piece)
            idx = -_np.ones(region.shape, _np.int64); idx[v, u] = _np.arange(len(v))
            rows, cols, w = [], [], []
            for dv, du, cost in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, 2 ** 0.5), (1, -1, 2 ** 0.5)):
                vv, uu = v + dv, u + du
                ok = (vv < region.shape[0]) & (uu >= 0) & (uu < region.shape[1])
                ok[ok] = piece[vv[ok], uu[ok]]
                rows.append(idx[v[ok], u[ok]]); cols.append(idx[vv[ok], uu[ok]]); w.append(_np.full(ok.sum(), cost))
            g = _coo((_np.concatenate(w), (_np.concatenate(rows), _np.concatenate(cols))), shape=(len(v), len(v))).tocsr()
            d0 = _dij(g, directed=False, indices=0)
            a = int(_np.argmax(d0)); da = _dij(g, directed=False, indices=a)
            b = int(_np.argmax(da)); db = _dij(g, directed=False, indices=b)
            D = da[b]
            k = (da >= end_share * D) & (db >= end_share * D)
            if not k.any():
                k[:] = True
            keep[v[k], u[k]] = True
        return keep
    _g.clear_of_ends = _geo_clear
