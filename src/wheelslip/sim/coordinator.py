"""The coordinator of a car with more than one motor in the compiled loop: each motor's C
library stepped on its view of the measurement, with the shared speed estimate, the request
split, the yaw limit and the rear stacks' stability scale, as
:meth:`wheelslip.control.multi.MultiMotorController.step` does in Python (the tests hold the two
loops equal channel by channel).

:class:`MultiSetup` lays a run out for :func:`multi_step`: each motor's C structs (its
inputs and outputs rows of two arrays, so compiled code indexes them by motor), the speed
estimator's library (``wheelslip_ctrl_speed``), the channels as numbers and the coordinator's
memory. (Nothing of :mod:`wheelslip.control` is imported here: this module's imports stamp its
numba cache.)
"""

from __future__ import annotations

import ctypes
import math
from typing import Any

import numpy as np
from numba import njit

from .. import jit_cache
from ..codegen.layout import C_DIAG_FIELD, C_INPUTS
from .ccall import call_speed, call_step

jit_cache.install()  # numba's cache follows this module's imports (before anything compiles)

#: Columns of the channels' integer table ``mi``: the motor's wheels (plant indices) in its
#: stack's rear slots, the other axle's in its front slots, whether it drives the front, the
#: order in which the motors step (the rear first: their stability scale holds the front).
MI_WHEEL0, MI_WHEEL1, MI_OTHER0, MI_OTHER1, MI_FRONT, MI_ORDER = range(6)
#: Columns of the float table ``mf``: peak drive and regen torque (N m), torque per unit of the
#: driver's share ``theta`` in drive and in regen (N m).
MF_DRIVE, MF_REGEN, MF_SHARE_DRIVE, MF_SHARE_REGEN = range(4)
#: The coordinator's memory ``mval``: speed estimate (m/s), its variance, the commands as one
#: torque for the estimator (N m), then each motor's active flag and its command (N m).
MV_VX, MV_VAR, MV_U_PREV, MV_REST = range(4)
#: ``idx``: the speed state's variance (a double index), the outputs' torque, kappa_ref and
#: stability scale (double indices) and active flag (an int32 index).
IX_VAR, IX_TORQUE, IX_KREF, IX_SCALE, IX_ACTIVE = range(5)


@njit(cache=True, **jit_cache.NO_NRT)
def yaw_caps_into(cmds, pairs, yaw_rate, vx, steering, yawp, caps, capped):
    """:func:`wheelslip.control.multi.yaw_caps` into ``caps`` (N m) where ``capped`` is 1;
    ``yawp`` = (on, tolerance, band, wheelbase, understeer, v_min)."""
    for j in range(capped.shape[0]):
        capped[j] = 0
    if yawp[0] == 0.0 or pairs.shape[0] == 0 or vx < yawp[5]:
        return
    err = yaw_rate - vx * steering / (yawp[3] + yawp[4] * vx * vx)
    excess = abs(err) - yawp[1]
    if excess <= 0.0:
        return
    keep = max(0.0, 1.0 - excess / yawp[2])
    for i in range(pairs.shape[0]):
        left = pairs[i, 0]
        right = pairs[i, 1]
        d = cmds[right] - cmds[left]
        if d * err > 0.0:
            if abs(cmds[right]) >= abs(cmds[left]):
                strong, weak = right, left
            else:
                strong, weak = left, right
            caps[strong] = cmds[weak] + (cmds[strong] - cmds[weak]) * keep
            capped[strong] = 1


@njit(cache=True, **jit_cache.NO_NRT)
def multi_step(y, vx_meas, d, vg, cin_idx, mc):
    """One sample of the coordinator (:meth:`MultiMotorController.step`) from the raw sensor
    vector ``y``, the front-wheel speed ``vx_meas`` (m/s), the driver's ``d`` = (request N m,
    brake, steering rad) and the ground-speed reading ``vg`` (m/s, NaN: none); ``mc``:
    :attr:`MultiSetup.args`. The commands are left in ``mc``'s memory (:data:`MV_REST`)."""
    mi, mf, yawp, pairs, addr, cin, coutf, couti, saddr, scin, sstate, idx, caps, capped, mv = mc
    n = mi.shape[0]
    w0 = cin_idx[0]
    for j in range(4):
        scin[w0 + j] = y[j]
    scin[cin_idx[1]] = y[4]
    scin[cin_idx[4]] = vx_meas
    scin[cin_idx[6]] = d[1]
    scin[cin_idx[8]] = vg
    vx = call_speed(saddr[0], saddr[1], saddr[2], mv[MV_U_PREV])
    mv[MV_VX] = vx
    mv[MV_VAR] = sstate[idx[IX_VAR]]
    req = d[0]
    drive = req >= 0.0
    if drive:
        theta = req / mf[0, MF_DRIVE]
    else:
        theta = req / mf[0, MF_REGEN] if mf[0, MF_REGEN] > 0.0 else 0.0
    act = mv[MV_REST:MV_REST + n]
    cmds = mv[MV_REST + n:MV_REST + 2 * n]
    yaw_caps_into(cmds, pairs, y[6], vx, d[2], yawp, caps, capped)
    scale = 1.0
    for i in range(n):
        j = mi[i, MI_ORDER]
        request = theta * (mf[j, MF_SHARE_DRIVE] if drive else mf[j, MF_SHARE_REGEN])
        if capped[j] != 0:  # the yaw limit lowers the strong side's request
            request = min(request, caps[j]) if request >= 0.0 else max(request, caps[j])
        row = cin[j]
        row[w0] = y[mi[j, MI_OTHER0]]
        row[w0 + 1] = y[mi[j, MI_OTHER1]]
        row[w0 + 2] = y[mi[j, MI_WHEEL0]]
        row[w0 + 3] = y[mi[j, MI_WHEEL1]]
        row[cin_idx[1]] = y[4]
        row[cin_idx[2]] = y[5]
        row[cin_idx[3]] = y[6]
        row[cin_idx[4]] = vx
        row[cin_idx[5]] = request
        row[cin_idx[6]] = d[1]
        row[cin_idx[7]] = d[2]
        row[cin_idx[8]] = vg
        call_step(addr[j, 0], addr[j, 1], addr[j, 2], addr[j, 3])
        t = coutf[j, idx[IX_TORQUE]]
        if mi[j, MI_FRONT] != 0:  # the rear stacks' stability layer holds the front motors too
            t = min(max(t, -scale * mf[j, MF_REGEN]), scale * mf[j, MF_DRIVE])
        else:
            scale = min(scale, coutf[j, idx[IX_SCALE]])
        cmds[j] = t
        act[j] = 1.0 if couti[j, idx[IX_ACTIVE]] != 0 else 0.0
    hi = cmds[0]
    lo = cmds[0]
    for j in range(1, n):
        hi = max(hi, cmds[j])
        lo = min(lo, cmds[j])
    mv[MV_U_PREV] = hi if hi > 0.0 else lo


def _double_index(struct: type, name: str) -> int:
    off = getattr(struct, name).offset
    assert off % 8 == 0, name  # doubles of the double build are 8-byte aligned
    return off // 8


class MultiSetup:
    """A multi-motor run laid out for :func:`multi_step`: ``motors``, each motor's bound C
    controller (:class:`~wheelslip.codegen.loader.BoundController`) in the plant's motor
    order; ``speed``: the bound library of the shared estimator (it has
    ``wheelslip_ctrl_speed``); ``channels``: the motors'
    :class:`~wheelslip.control.multi.MotorChannel`; ``shares``: torque per unit share in
    drive and in regen per motor (N m); ``pairs``: the left-right wheel-motor pairs; ``yaw``:
    the :class:`~wheelslip.control.multi.YawLimit`. ``diag_names`` / ``diag_src`` /
    ``diag_idx``: the coordinator's recorded diagnostics and where the loop reads each (0 the
    motors' double outputs, 1 their int32 outputs, 3 the coordinator's memory), in the order of
    :attr:`MultiMotorController.diagnostics`. KeyError if a diagnostic has no C field."""

    def __init__(self, motors: list[Any], speed: Any, channels: tuple[Any, ...],
                 shares: tuple[tuple[float, ...], tuple[float, ...]],
                 pairs: tuple[tuple[int, int], ...], yaw: Any,
                 diag_of: Any) -> None:
        n = len(motors)
        h0 = motors[0].kernel_handles()
        ti, to = h0["inputs_type"], h0["outputs_type"]
        self._keep: list[Any] = []
        self.cin = np.zeros((n, ctypes.sizeof(ti) // 8))
        out = np.zeros((n, ctypes.sizeof(to) // 8))
        self.coutf = out
        self.couti = out.view(np.int32)
        addr = np.zeros((n, 4), dtype=np.int64)
        for j, m in enumerate(motors):
            h = m.kernel_handles()
            st = h["state_type"]()
            st.prm = h["params"]
            h["init"](ctypes.byref(st))
            i_s, o_s = ti.from_buffer(self.cin[j]), to.from_buffer(out[j])
            self._keep += [st, i_s, o_s]
            addr[j] = (h["step"], ctypes.addressof(st), ctypes.addressof(i_s),
                       ctypes.addressof(o_s))
        hs = speed.kernel_handles()
        if hs["speed"] is None:  # pragma: no cover - coordination() builds it with the flag
            raise KeyError("the speed library has no wheelslip_ctrl_speed")
        sst = hs["state_type"]()
        sst.prm = hs["params"]
        hs["init"](ctypes.byref(sst))
        sin = hs["inputs_type"]()
        self._keep += [sst, sin]
        self.scin = np.ctypeslib.as_array(
            (ctypes.c_double * (ctypes.sizeof(sin) // 8)).from_address(ctypes.addressof(sin)))
        self.sstate = np.ctypeslib.as_array(
            (ctypes.c_double * (ctypes.sizeof(sst) // 8)).from_address(ctypes.addressof(sst)))
        saddr = np.array([hs["speed"], ctypes.addressof(sst), ctypes.addressof(sin)],
                         dtype=np.int64)
        ig = C_INPUTS.index("ground_speed")
        self.cin[:, ig] = math.nan  # a car without the sensor: no reading, ever
        mi = np.zeros((n, 6), dtype=np.int64)
        mf = np.zeros((n, 4))
        order = sorted(range(n), key=lambda j: channels[j].front)
        for j, c in enumerate(channels):
            mi[j, :5] = (c.wheels[0], c.wheels[1], c.others[0], c.others[1], int(c.front))
            mi[j, MI_ORDER] = order[j]
            mf[j] = (c.drive_max, c.regen_max, shares[0][j], shares[1][j])
        yawp = np.array([float(yaw.on), yaw.tolerance, yaw.band, yaw.wheelbase,
                         yaw.understeer, yaw.v_min])
        pr = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        idx = np.array([_double_index(hs["state_type"], "speed_var"),
                        _double_index(to, "motor_torque"), _double_index(to, "kappa_ref"),
                        _double_index(to, "stability_scale"), to.active.offset // 4],
                       dtype=np.int64)
        self.idx = idx
        self.mval = np.zeros(MV_REST + 2 * n)
        self.args = (mi, mf, yawp, pr, addr, self.cin, out, self.couti, saddr, self.scin,
                     self.sstate, idx, np.zeros(n), np.zeros(n, dtype=np.int64), self.mval)
        self.cin_idx = np.array([_double_index(ti, f) for f in C_INPUTS], dtype=np.int64)
        # the recorded diagnostics, as MultiMotorController.diagnostics names them
        kinds = {f: k for f, k in to._fields_}
        names, src, at = ["vx_est", "vx_var"], [3, 3], [MV_VX, MV_VAR]
        n_out, n_int = out.shape[1], self.couti.shape[1]
        for j, c in enumerate(channels):
            for k in diag_of(motors[j]):
                if k in ("vx_est", "vx_var"):
                    continue
                f = C_DIAG_FIELD.get(k, k)
                if f not in kinds:
                    raise KeyError(f"diagnostic {k}: no C output field {f}")
                names.append(f"{c.name}_{k}")
                if kinds[f] is ctypes.c_int32:
                    src.append(1)
                    at.append(j * n_int + getattr(to, f).offset // 4)
                else:
                    src.append(0)
                    at.append(j * n_out + _double_index(to, f))
            names += [f"{c.name}_active", f"{c.name}_torque_cmd"]
            src += [3, 3]
            at += [MV_REST + j, MV_REST + n + j]
        self.diag_names = tuple(names)
        self.diag_src = np.array(src, dtype=np.int64)
        self.diag_idx = np.array(at, dtype=np.int64)


def idle_args() -> tuple[np.ndarray, ...]:
    """:attr:`MultiSetup.args` of a one-motor run (never read; the loop's argument types)."""
    z2 = np.zeros((1, 1))
    return (np.zeros((1, 6), dtype=np.int64), np.zeros((1, 4)), np.zeros(6),
            np.zeros((0, 2), dtype=np.int64), np.zeros((1, 4), dtype=np.int64), z2, z2,
            np.zeros((1, 2), dtype=np.int32), np.zeros(3, dtype=np.int64), np.zeros(1),
            np.zeros(1), np.zeros(5, dtype=np.int64), np.zeros(1), np.zeros(1, dtype=np.int64),
            np.zeros(MV_REST + 2))
