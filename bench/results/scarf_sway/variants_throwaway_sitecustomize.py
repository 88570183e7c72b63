"""Throwaway experiment patch (runs/s38; put its folder on PYTHONPATH as sitecustomize.py so workers load it too).

S38_RIDE_PAUSE=<s>: hold still after the rail ride, before the swing.
S38_AHEAD=<m>: the swing's end and the lowering moved this far along the row, the way joint 1 turns (negative: against it).
S38_SHAPE=<P s> [S38_SHAPER=zv|zvd] [S38_SHAPE_SWING=1]: input-shape the ride (and the swing) against a sway of period P.
"""
import os
if os.environ.get("S38_RIDE_PAUSE"):
    import sim.backend as _b
    _pause = float(os.environ["S38_RIDE_PAUSE"])
    _orig_rail = _b.SimRobot._rail
    def _rail(self, s):
        r = _orig_rail(self, s)
        if not self.tw.arm.pinch.empty:
            self._timed_settle(_pause)
        return r
    _b.SimRobot._rail = _rail
if os.environ.get("S38_AHEAD"):
    import numpy as _np
    import sim.backend as _b3
    _ahead = float(os.environ["S38_AHEAD"])
    _orig_lp3 = _b3._lowering_path
    _orig_solve = _b3.solve_grasp
    def _plan_place(tub_floor, heading, cfg, q_seed):
        r = _orig_plan(tub_floor, heading, cfg, q_seed)
        if isinstance(r, str):
            return r
        carry_here, over, lowering = r
        s = _np.sign(over[0] - carry_here[0])  # which way joint 1 turns in the swing
        p = _np.asarray(tub_floor, float)[:2]
        t = s * _np.array([-p[1], p[0]]) / max(_np.linalg.norm(p), 1e-9)
        shifted = _np.asarray(tub_floor, float).copy(); shifted[:2] += _ahead * t
        a, b = cfg.arm, cfg.baskets
        try:
            over, *lowering = _orig_lp3(tuple(_np.round(shifted, 6)), a.carry_height_m, b.release_above_floor_m,
                                       b.lower_start_far_m, b.lower_end_far_m)
        except _b3.UnreachableError as exc:
            return str(exc)
        if os.environ.get("S38_DEBUG"):
            print("ahead", s, t, over[0], carry_here[0], flush=True)
        return carry_here, over, lowering
    _orig_plan = _b3.plan_place
    _b3.plan_place = _plan_place
if os.environ.get("S38_SHAPE"):
    # Input shaping (crane anti-sway): the motion's cosine progress convolved with impulses that cancel a
    # pendulum of period P. Applied to the rail ride with a garment held and (S38_SHAPE_SWING) the swing after it.
    import numpy as _np
    import sim.robot as _r
    import sim.backend as _b4
    _P = float(os.environ["S38_SHAPE"])
    _kind = os.environ.get("S38_SHAPER", "zvd")
    _imp = {"zv": ([0.5, 0.5], [0.0, 0.5]), "zvd": ([0.25, 0.5, 0.25], [0.0, 0.5, 1.0])}[_kind]
    def _profile(n, dt):
        amps, times = _imp
        lags = [int(round(t * _P / dt)) for t in times]
        total = n + lags[-1]
        i = _np.arange(1, total + 1)[:, None] - _np.array(lags)[None, :]
        s = 0.5 - 0.5 * _np.cos(_np.pi * _np.clip(i / n, 0.0, 1.0))
        return s @ _np.array(amps)
    def _move_rail(self, s_target, step, dt):
        lo, hi = self.rail_travel
        delta = float(s_target) - self.rail_s
        if abs(delta) < 1e-6:
            return
        n = max(1, int(_np.ceil(abs(delta) * (_np.pi / 2) / self.rail_speed_mps / dt)))
        start = self.rail_s
        for s in (_profile(n, dt) if getattr(self, "_s38_shape", False) else 0.5 - 0.5 * _np.cos(_np.pi * _np.arange(1, n + 1) / n)):
            self.rail_s = start + s * delta
            self._place_carriage()
            step()
    _orig_mj = _r.SimArm.move_joints
    def _move_joints(self, q_target, step, dt):
        if not getattr(self, "_s38_shape_next_move", False):
            return _orig_mj(self, q_target, step, dt)
        self._s38_shape_next_move = False
        q_target = _np.asarray(q_target, dtype=_np.float64)
        delta = q_target - self.q
        duration = float(_np.max(_np.abs(delta) * (_np.pi / 2) / (_r.MAX_SPEED * self.speed_scale)))
        n = max(1, int(_np.ceil(duration / dt)))
        start = self.q.copy(); path = []
        prof = _profile(n, dt)
        for k, s in enumerate(prof, 1):
            self.q = start + s * delta
            self._apply(self.q, self.opening)
            step()
            if k % 10 == 0 or k == len(prof):
                path.append(self.q.tolist())
        return path
    _r.SimArm.move_rail, _r.SimArm.move_joints = _move_rail, _move_joints
    _orig_rail4 = _b4.SimRobot._rail
    def _rail4(self, s):
        held = not self.tw.arm.pinch.empty
        self.tw.arm._s38_shape = held
        try:
            return _orig_rail4(self, s)
        finally:
            self.tw.arm._s38_shape = False
            self.tw.arm._s38_shape_next_move = held and bool(os.environ.get("S38_SHAPE_SWING"))
    _b4.SimRobot._rail = _rail4
