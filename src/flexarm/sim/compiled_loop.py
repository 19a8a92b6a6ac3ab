"""The closed loop in one numba kernel, for compiled plants and compiled controllers.

:func:`flexarm.sim.simulate` uses it automatically when the plant offers
``compiled_rhs()``, the controller offers ``compiled_kernel(ref)`` (a kernel for that
reference) and every measured signal is a selection of state components
(``plant.state_indices(name)``) with the :class:`~flexarm.sim.sensors.SensorSuite`'s own
Gaussian noise, quantization or differencing (a subclass with another noise model runs the
readable loop). The noise is drawn before the run by the sensors' generator, in the order
the readable loop draws it (:meth:`~flexarm.sim.sensors.SensorSuite.noise_table`):
``n_samples`` x (noisy channels) floats, no more than the logged measurements. The timing
is exactly that of the Python loop (``sim/loop.py``); ``tests/test_sim_compiled.py`` holds the two equal.

Controller kernel protocol
--------------------------
``controller.compiled_kernel(ref)`` returns ``None`` (not supported: the Python loop
runs) or ``(fn, state, params, log_names)`` where ``fn(t, y, state, params, log) -> u``
is a module-level ``numba.njit`` function or a :class:`~flexarm.kernel.Kernel` (never a
closure: see :mod:`flexarm.sim.kernel_cache`), ``y`` the measurements concatenated in the order of
``controller.measurements``, ``state`` a float array the kernel updates in place,
``log`` a float buffer it fills, named by ``log_names`` (a list of ``(name, size)``; a
size ``()`` is one scalar per sample).
A kernel returns non-finite values where its readable law would fail: the loop stops and
:func:`flexarm.sim.simulate` reruns the readable loop, which reports the failure (or raises
the law's own error) at the same sample.
"""

from __future__ import annotations

import numba
import numpy as np

from flexarm.sim.integrators import rk4_hold_into
from flexarm.sim.sensors import SensorSuite


@numba.njit(inline="always")  # takes functions: see flexarm.kernel
def closed_loop(x0, n_samples, period, h, w_all, ch_index, ch_res, ch_src, ch_noise, noise,
                limits, delay, cstate, cparams, n_log, p, max_state, keep_logs, f, ctrl_fn):
    """The loop for plant right-hand side ``f(x, u, w, p, out)`` (writing dx/dt into ``out``)
    and controller kernel ``ctrl_fn``.

    Generic over both; :func:`flexarm.sim.kernel_cache.loop_kernel` gives the cached entry
    point for one pair. Channel ``j`` adds ``noise[k, ch_noise[j]]`` (none where -1) before
    it is quantized, as :class:`~flexarm.sim.sensors.SensorSuite` does. Without
    ``keep_logs`` the measurements and the controller's log are not stored (``ys`` and
    ``logs`` have no rows): a run for its metrics only.
    """
    nx = x0.shape[0]
    nsub = w_all.shape[0] // n_samples
    ny = ch_index.shape[0]
    nu = limits.shape[0]
    xs = np.empty((n_samples, nx))
    n_kept = n_samples if keep_logs else 0
    ys = np.empty((n_kept, ny))
    u_cmds = np.empty((n_samples, nu))
    us = np.empty((n_samples, nu))
    logs = np.empty((n_kept, n_log))
    y = np.empty(ny)
    prev = np.empty(ny)
    log = np.zeros(n_log)
    pending = np.zeros((delay + 1, nu))
    u = np.empty(nu)
    x = x0.copy()
    work = np.empty((5, nx))  # the integrator's stages
    status = 0
    n_done = n_samples
    for k in range(n_samples):
        t = k * period
        for j in range(ny):  # sensors: noisy, quantized state components, then differences
            if ch_src[j] < 0:
                v = x[ch_index[j]]
                if ch_noise[j] >= 0:
                    v = v + noise[k, ch_noise[j]]
                if ch_res[j] > 0.0:
                    v = np.rint(v / ch_res[j]) * ch_res[j]
                y[j] = v
        for j in range(ny):
            s = ch_src[j]
            if s >= 0:
                y[j] = 0.0 if k == 0 else (y[s] - prev[s]) / period
        for j in range(ny):
            prev[j] = y[j]
        u_cmd = ctrl_fn(t, y, cstate, cparams, log)
        finite = True
        for i in range(nu):
            if not np.isfinite(u_cmd[i]):
                finite = False
        if not finite:
            status = 2
            n_done = k
            break
        for i in range(nu):  # limits, then the delay line
            pending[delay, i] = min(max(u_cmd[i], -limits[i]), limits[i])
        for i in range(nu):
            u[i] = pending[0, i]
        for d in range(delay):
            pending[d] = pending[d + 1]
        xs[k] = x
        u_cmds[k] = u_cmd
        us[k] = u
        if keep_logs:
            ys[k] = y
            logs[k] = log
        rk4_hold_into(x, u, w_all[k * nsub:(k + 1) * nsub], p, h, f, work)  # input held, w per substep
        bounded = True  # max |x| <= max_state, False for NaN too (no temporary array)
        for i in range(nx):
            if not abs(x[i]) <= max_state:
                bounded = False
        if not bounded:
            status = 1
            n_done = k + 1
            break
    return xs, ys, u_cmds, us, logs, x, status, n_done


def sensor_channels(plant, sensors, measurements):
    """Channel tables of the compiled loop, or None when the sensors need the readable loop.

    The controller's measurements come first, in its order (the kernel's ``y``), then
    any other listed signal and the sources of differences. Returns
    ``(index, resolution, source, noise_column, layout)``: per channel the state index, the
    quantization step (0: none), the channel it is differenced from (-1: read directly) and
    its column of :meth:`SensorSuite.noise_table` (-1: noiseless); ``layout`` maps each
    signal name to its channel slice.
    """
    if type(sensors) is not SensorSuite:  # a subclass: another noise model, its own read
        return None
    names = list(measurements) + [s for s in sensors.signals if s not in measurements]
    names += [src for s, src in sensors.differentiate.items() if s in names and src not in names]
    index, res, src_name, layout = [], [], [], {}
    for name in names:
        direct = name not in sensors.differentiate
        idx = plant.state_indices(name if direct else sensors.differentiate[name])
        if idx is None:
            return None
        start = len(index)
        index.extend(int(i) if direct else 0 for i in idx)
        res.extend([sensors.resolution.get(name, 0.0) if direct else 0.0] * len(idx))
        src_name.extend([None if direct else (sensors.differentiate[name], i) for i in range(len(idx))])
        layout[name] = slice(start, len(index))
    source = [-1 if s is None else layout[s[0]].start + s[1] for s in src_name]
    column = np.full(len(index), -1, np.int64)  # noise columns in the order sensors draw
    noisy = [i for name in sensors.noisy_sources() for i in range(len(index))[layout[name]]]
    column[noisy] = np.arange(len(noisy))
    return (np.array(index, np.int64), np.array(res, float), np.array(source, np.int64), column,
            layout)
