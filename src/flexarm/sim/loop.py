"""The sampled-data closed loop.

Timing (tested in ``tests/test_sim_timing.py``)
------------------------------------------------
At each sample ``t_k = k T``, k = 0 .. N-1 with ``N = round(duration / T)``:

1. the sensors read the plant outputs at ``x(t_k)`` (quantization, noise, backward
   differences);
2. the controller computes ``u_k = step(t_k, y_k, ref)``; the first update is at t = 0;
3. actuator limits clip it;
4. with ``delay_steps = d`` the plant receives ``u_{k-d}`` (zero before the first), a
   d-sample computation delay;
5. the input is held (ZOH) while the plant is integrated to ``t_{k+1}``; disturbances are
   evaluated at the start of each integrator substep and held over it.

The Result holds samples k = 0 .. N-1 (state, outputs, measurements and inputs at
``t_k``) plus the final state at ``t_N`` in ``meta["x_final"]``.
"""

from __future__ import annotations

import time

import numba
import numpy as np

from flexarm.errors import DivergenceError, ParameterError
from flexarm.metrics import max_abs, tracking_metrics
from flexarm.sim.actuators import TorqueLimits
from flexarm.sim.compiled_loop import sensor_channels
from flexarm.sim.disturbances import Disturbance
from flexarm.sim.integrators import Integrator
from flexarm.sim.kernel_cache import CompileClock, loop_kernel
from flexarm.sim.result import Result
from flexarm.sim.sensors import SensorSuite

#: Most values the logs of one run may hold (8 bytes each, 0.8 GB), checked before allocating.
MAX_LOGGED_VALUES = 100_000_000
#: Most integrator substeps per control period.
MAX_SUBSTEPS = 100_000
#: What a run may record (``simulate(record=...)``).
RECORDS = ("all", "metrics")


def simulate(plant, controller, reference, duration_s, x0, *, sensors=None, actuators=None,
             disturbance=None, integrator="rk4", substep_s=None, delay_steps=0,
             tracked_output="q", compiled=True, compiled_loop=True, max_state=1e8, progress=None,
             meta=None, adjusting_band=1e-3, on_compile=None, record="all") -> Result:
    """Run the closed loop and return a :class:`Result` with metrics.

    Parameters
    ----------
    plant : Plant
    controller : Controller
        Its ``period_s`` is the sample period T.
    reference : Reference or object
        Passed to ``controller.step``; when it has ``evaluate`` (a joint reference) its
        position and first two derivatives are logged as ``ref``, ``ref_d1``, ``ref_d2``
        and ``e = ref - <tracked_output>`` (a task-space path: :func:`tracking_error`).
    duration_s : float
    x0 : (n_states,) array
    sensors : SensorSuite, optional
        Default: exact signals named by ``controller.measurements``.
    actuators : TorqueLimits, optional
    disturbance : Disturbance, optional
    integrator : {"rk4", "adaptive"}
    substep_s : float, optional
        RK4 step (default from ``plant.fastest_mode_rad_s``).
    delay_steps : int
        Computation delay in samples (0 or more).
    compiled, compiled_loop : bool
        Use the plant's compiled right-hand side; run the whole loop compiled where the
        controller has a kernel (:mod:`flexarm.sim.compiled_loop`). False: the readable loop.
        Where a compiled run stops on a non-finite controller output, or on a non-finite
        state the plant calls its fault (``plant.compiled_fault(params)``: its compiled
        right-hand side met what :meth:`dynamics` refuses), the readable loop reruns (on the
        readable plant after a plant fault) and raises the readable error at the same sample.
    progress : callable(k, N), optional
        Called every 1 % of the run.
    on_compile : callable(), optional
        Called once if numba has to compile (not just load) a kernel: the first run of a
        plant and controller on this machine.
    record : {"all", "metrics"}
        ``"all"``: every signal. ``"metrics"``: what the metrics are computed from (state,
        inputs, disturbance, plant outputs, ``ref`` and ``e``), not the measurements
        (``y.*``), the controller's logs (``ctrl.*``) nor the reference's derivatives
        (``ref_d1``, ``ref_d2``): the same metrics, bit for bit, at less cost (sweeps).

    ``metrics["wall_time"]`` and ``real_time_factor`` exclude compilation and the loading
    of compiled kernels, which ``metrics["compile_s"]`` (also in meta) reports.

    Raises
    ------
    DivergenceError
        On a non-finite state or ``max |x| > max_state`` (or a non-finite controller output);
        carries the partial Result with every signal of the samples computed before.
    """
    period = controller.period_s
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ParameterError(f"duration_s: must be positive, got {duration_s}")
    periods = duration_s / period
    if not periods <= MAX_LOGGED_VALUES:
        raise ParameterError(f"duration_s: {duration_s:g} s is {periods:.3g} periods of {period:g} s, over "
                             f"the limit of {MAX_LOGGED_VALUES:.0e} samples")
    n_samples = int(round(periods))
    if n_samples < 1:
        raise ParameterError(f"duration_s ({duration_s}) is shorter than one period ({period})")
    if record not in RECORDS:
        raise ParameterError(f"record: expected one of {RECORDS}, got {record!r}")
    keep_logs = record == "all"
    if not 0 <= delay_steps < n_samples:
        raise ParameterError(f"delay_steps: must be >= 0 and less than the run's {n_samples} samples, "
                             f"got {delay_steps}")
    x = np.array(x0, float)
    if x.shape != (plant.n_states,):
        raise ParameterError(f"x0: expected shape ({plant.n_states},), got {x.shape}")
    sensors = sensors or SensorSuite(controller.measurements)
    actuators = actuators or TorqueLimits(None)
    disturbance = disturbance or Disturbance(plant.n_disturbances)
    clock = CompileClock(on_compile)
    with clock:
        stepper = Integrator(plant, period, method=integrator, substep_s=substep_s, compiled=compiled)
        outputs0 = plant.outputs(x)
        _check_sizes(plant, outputs0, n_samples, stepper, automatic_substep=substep_s is None)
        sensors.check(outputs0, controller.measurements)
        sensors.reset()
        y0 = sensors.read(outputs0, period)
        controller.reset(0.0, y0, reference)
        sensors.reset()
        plan = None
        if compiled_loop:
            plan = _compiled_plan(plant, controller, reference, sensors, stepper, x, n_samples,
                                  period, actuators, disturbance, delay_steps, max_state, clock,
                                  keep_logs)
        compiling_before = clock.seconds
        wall0 = time.perf_counter()
        raw = None
        if plan is not None:
            try:
                raw = _run_compiled(plan, plant, sensors, progress)
            except (*NUMERICAL_FAILURES, _ControllerFault, _PlantFault) as exc:
                # rerun readably: its error, its place (a plant fault: on the readable plant)
                controller.reset(0.0, y0, reference)
                sensors.reset()
                plan = None
                if isinstance(exc, _PlantFault):
                    stepper = Integrator(plant, period, method=integrator, substep_s=substep_s,
                                         compiled=False)
        if raw is None:
            raw = _run_python(plant, controller, reference, x, n_samples, period, sensors, actuators,
                              disturbance, stepper, delay_steps, max_state, progress, keep_logs)
        elapsed = time.perf_counter() - wall0
    compiling_in_run = clock.seconds - compiling_before
    wall = elapsed - compiling_in_run
    compile_s = clock.seconds
    logs, out_logs, y_logs, ctrl_logs, failure, x, ctrl_time = raw

    n_done = n_samples if failure is None else failure[3]
    t_arr = np.arange(n_done) * period
    signals = {name: arr[:n_done] for name, arr in logs.items()}
    signals.update({name: arr[:n_done] for name, arr in out_logs.items()})
    signals.update({f"y.{k}": v[:n_done] for k, v in y_logs.items()})
    signals.update({f"ctrl.{k}": v[:n_done] for k, v in ctrl_logs.items()})
    units = {"u": "N m", "u_cmd": "N m", "w": "N m"}
    units.update(plant.output_units())
    units.update({f"ctrl.{k}": v for k, v in controller.log_units().items()})
    labels = {"x": list(plant.state_labels), "u": list(plant.input_labels),
              "u_cmd": list(plant.input_labels), "w": list(plant.disturbance_labels)}
    metrics = {}
    if hasattr(reference, "evaluate") and n_done > 0:
        ref_order = int(min(2, reference.smoothness)) if keep_logs else 0
        ref_log = reference.sample(t_arr, ref_order)
        signals["ref"] = ref_log[:, 0]
        if keep_logs:  # a C0/C1 reference: the missing derivatives are NaN
            for order in (1, 2):
                signals[f"ref_d{order}"] = (ref_log[:, order] if order <= ref_order
                                            else np.full((n_done, reference.n), np.nan))
        units["ref"] = units.get(tracked_output, "")
        e = tracking_error(reference, signals, tracked_output, t_arr)
        if e is not None:
            signals["e"] = e
            units["e"] = units["ref"]
            if n_done > 1:
                metrics.update(tracking_metrics(t_arr, signals["e"], signals["u"], adjusting_band))
    if "tau_elastic" in signals and n_done > 0:
        metrics["max_abs_tau_elastic"] = max_abs(signals["tau_elastic"]).tolist()
    if n_done > 0:
        metrics["max_abs_u_cmd"] = max_abs(signals["u_cmd"]).tolist()
    metrics["wall_time"] = wall
    metrics["compile_s"] = compile_s
    metrics["real_time_factor"] = n_done * period / wall if wall > 0 else float("inf")
    # in the compiled loop the controller is not timed apart: NaN
    metrics["controller_us_per_step"] = 1e6 * ctrl_time / max(n_done, 1)
    full_meta = dict(meta or {})
    full_meta.update(tracked_output=tracked_output, period_s=period, duration_s=duration_s,
                     integrator=integrator, substeps=stepper.nsub, substep_s=stepper.h,
                     compiled=stepper.is_compiled, compiled_loop=plan is not None, compile_s=compile_s,
                     delay_steps=delay_steps,
                     torque_limit=None if actuators.limit is None else actuators.limit.tolist())
    full_meta["x_final"] = x.tolist()
    if failure is not None:
        message, t_fail, state, _ = failure
        partial = Result(t_arr, signals, units, labels, full_meta, metrics, success=False,
                         message=message)
        raise DivergenceError(message, t=t_fail, state=state, partial=partial)
    return Result(t_arr, signals, units, labels, full_meta, metrics)


def tracking_error(reference, signals: dict, tracked_output: str, t) -> np.ndarray | None:
    """The run's error ``e``: ``ref - <tracked_output>`` where the two have one shape; for a
    task-space path (a reference with ``positions(t)``, the
    :class:`~flexarm.paths.path_reference.PathReference`) tracked by ``ee_position``, the tool
    point's offset from the desired point ``sigma(lam_d(t))`` in the path's position
    coordinates (m); None otherwise."""
    out = signals.get(tracked_output)
    if out is None:
        return None
    if tracked_output == "ee_position" and hasattr(reference, "positions"):
        target = reference.positions(t)
        return target - out[:, :target.shape[1]]
    return signals["ref"] - out if out.shape == signals["ref"].shape else None


def _check_sizes(plant, outputs, n_samples, stepper, automatic_substep):
    """Refuse a run whose substeps exceed :data:`MAX_SUBSTEPS` or logs :data:`MAX_LOGGED_VALUES`."""
    if stepper.nsub > MAX_SUBSTEPS:
        why = (f" (automatic: the plant's fastest mode, {plant.fastest_mode_rad_s():.3g} rad/s, is too "
               "fast for the period; a stiffer plant needs more substeps)" if automatic_substep else "")
        raise ParameterError(f"substep_s: {stepper.h:.3g} s splits each period into {stepper.nsub} "
                             f"substeps, over the limit of {MAX_SUBSTEPS}{why}")
    width = (plant.n_states + 2 * plant.n_inputs + plant.n_disturbances
             + sum(int(np.size(v)) for v in outputs.values()))
    values = n_samples * max(width, stepper.nsub * plant.n_disturbances)
    if values > MAX_LOGGED_VALUES:
        raise ParameterError(
            f"duration_s: {n_samples} samples x {values // n_samples} logged values = {values:.3g}, over "
            f"the limit of {MAX_LOGGED_VALUES:.0e} ({8 * MAX_LOGGED_VALUES / 1e9:.1f} GB); shorten the "
            "run or lengthen the period")


#: Numerical errors of a blown-up integration step, reported as divergence.
NUMERICAL_FAILURES = (np.linalg.LinAlgError, FloatingPointError, ZeroDivisionError, OverflowError)


class _ControllerFault(Exception):
    """A compiled controller returned a non-finite output: the readable law says why (it may
    raise, e.g. a WorkspaceError naming the path point)."""


class _PlantFault(Exception):
    """A compiled plant stopped where its readable dynamics raises (``plant.compiled_fault``):
    the readable plant says why."""


def _run_python(plant, controller, reference, x, n_samples, period, sensors, actuators, disturbance,
                stepper, delay_steps, max_state, progress, keep_logs=True):
    """The readable loop (the reference for the compiled one); without ``keep_logs`` the
    measurements and the controller's logs are not kept."""
    nu = plant.n_inputs
    logs = {"x": np.empty((n_samples, plant.n_states)), "u_cmd": np.empty((n_samples, nu)),
            "u": np.empty((n_samples, nu)), "w": np.empty((n_samples, plant.n_disturbances))}
    out_logs = {k: np.empty((n_samples,) + np.shape(v)) for k, v in plant.outputs(x).items()}
    y_logs: dict[str, np.ndarray] = {}
    ctrl_logs: dict[str, list] = {}
    pending = [np.zeros(nu)] * delay_steps
    sub_offsets = stepper.h * np.arange(stepper.nsub)
    w_all = None if disturbance.profiles else np.zeros((stepper.nsub, plant.n_disturbances))
    stride = max(1, n_samples // 100)
    ctrl_time = 0.0
    failure = None
    for k in range(n_samples):
        t = k * period
        outputs = plant.outputs(x)
        y = sensors.read(outputs, period)
        c0 = time.perf_counter()
        u_cmd = np.asarray(controller.step(t, y, reference), float)
        ctrl_time += time.perf_counter() - c0
        if u_cmd.shape != (nu,) or not np.all(np.isfinite(u_cmd)):
            failure = (f"controller returned {u_cmd!r} at t = {t:.6g} s (expected {nu} finite values)",
                       t, x.copy(), k)
            break
        u = actuators.apply(u_cmd)
        if delay_steps:
            pending.append(u)
            u_applied = pending.pop(0)
        else:
            u_applied = u
        w_seq = w_all if w_all is not None else disturbance.sample(t + sub_offsets)
        logs["x"][k] = x
        logs["u_cmd"][k] = u_cmd
        logs["u"][k] = u_applied
        logs["w"][k] = w_seq[0]
        for name, v in outputs.items():
            out_logs[name][k] = v
        if keep_logs:
            for name, v in y.items():
                if name not in y_logs:
                    y_logs[name] = np.empty((n_samples,) + np.shape(v))
                y_logs[name][k] = v
            for name, v in controller.log().items():
                ctrl_logs.setdefault(name, []).append(np.array(v, float))
        x_prev = x
        try:
            x = stepper.advance(t, x, u_applied, w_seq)
        except NUMERICAL_FAILURES as exc:  # e.g. a singular mass matrix of a blown-up state
            x = np.full_like(x_prev, np.nan)
            integrator_error = f"{type(exc).__name__}: {exc}"
        else:
            integrator_error = ""
        if not np.abs(x).max() <= max_state:  # also catches NaN
            t_bad = (k + 1) * period
            failure = (f"simulation diverged at t = {t_bad:.6g} s: state {np.array2string(x, precision=4)} "
                       f"(last finite state at t = {t:.6g} s: {np.array2string(x_prev, precision=4)})"
                       + (f"; the integrator raised {integrator_error}" if integrator_error else ""),
                       t_bad, x_prev.copy(), k + 1)
            break
        if progress is not None and (k % stride == 0 or k == n_samples - 1):
            progress(k + 1, n_samples)
    ctrl = {name: np.stack(v) for name, v in ctrl_logs.items() if v}
    return logs, out_logs, y_logs, ctrl, failure, x, ctrl_time


def _compiled_plan(plant, controller, reference, sensors, stepper, x, n_samples, period, actuators,
                   disturbance, delay_steps, max_state, clock, keep_logs):
    """The compiled loop and its arguments, loaded (or compiled) here, or None when the
    whole loop cannot run compiled (see :mod:`flexarm.sim.compiled_loop` for the conditions)."""
    if not (stepper.is_compiled and hasattr(controller, "compiled_kernel")):
        return None
    channels = sensor_channels(plant, sensors, controller.measurements)
    if channels is None:
        return None
    kernel = controller.compiled_kernel(reference)
    if kernel is None:
        return None
    (index, res, source, noise_column, layout), (fn, cstate, cparams, log_names) = channels, kernel
    f, p = stepper.rhs
    nsub = stepper.nsub
    if disturbance.profiles:
        times = (np.arange(n_samples)[:, None] * period + stepper.h * np.arange(nsub)[None, :]).ravel()
        w_all = disturbance.sample(times)
    else:
        w_all = np.zeros((n_samples * nsub, plant.n_disturbances))
    limits = (np.full(plant.n_inputs, np.inf) if actuators.limit is None
              else np.asarray(actuators.limit, float))
    n_log = sum(_log_width(size) for _, size in log_names)
    noise = sensors.noise_table(n_samples, {name: sl.stop - sl.start for name, sl in layout.items()})
    args = (x, n_samples, period, stepper.h, w_all, index, res, source, noise_column, noise, limits,
            int(delay_steps), cstate, cparams, n_log, p, float(max_state), bool(keep_logs))
    with clock.loading():  # import the generated module, load the loop from the cache (or compile)
        loop = loop_kernel(f, fn)
        loop.compile(tuple(numba.typeof(a) for a in args))
    return loop, args, layout, log_names, nsub


def _log_width(size) -> int:
    """Floats of a controller-kernel log entry: ``size`` values, or one for ``()`` (a scalar)."""
    return 1 if size == () else int(size)


def _run_compiled(plan, plant, sensors, progress):
    """The same loop in one numba kernel; returns what :func:`_run_python` returns."""
    loop, args, layout, log_names, nsub = plan
    n_samples, period, w_all = args[1], args[2], args[4]
    xs, ys, u_cmds, us, clog, x_end, status, n_done = loop(*args)
    if progress is not None:
        progress(n_samples, n_samples)
    logs = {"x": xs, "u_cmd": u_cmds, "u": us, "w": w_all[::nsub]}
    out_logs = plant.outputs_batch(xs[:n_done])
    keep_logs = args[-1]
    y_logs = {name: ys[:, sl] for name, sl in layout.items() if keep_logs and name in sensors.signals}
    ctrl, start = {}, 0
    for name, size in log_names if keep_logs else ():
        width = _log_width(size)
        ctrl[name] = clog[:, start] if size == () else clog[:, start:start + width]
        start += width
    failure = None
    if status == 1 and plant.compiled_fault(args[15]):
        raise _PlantFault
    if status == 1:
        t_bad = n_done * period
        failure = (f"simulation diverged at t = {t_bad:.6g} s: state {np.array2string(x_end, precision=4)} "
                   f"(last finite state at t = {t_bad - period:.6g} s: "
                   f"{np.array2string(xs[n_done - 1], precision=4)})", t_bad, xs[n_done - 1].copy(), n_done)
    elif status == 2:
        raise _ControllerFault
    return logs, out_logs, y_logs, ctrl, failure, x_end, float("nan")
