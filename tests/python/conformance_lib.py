#!/usr/bin/env python3
"""ctypes driver of the FMI 2.0 conformance suite (tests/python/test_conformance.py).

It loads one FMU's shared library with ctypes and calls the 34 ``fmi2*`` functions directly (no fmpy
wrapper in between, so that NULL pointers, wrong lengths and foreign handles really reach the FMU), with
a real ``fmi2CallbackFunctions`` struct. The logger is C-variadic; two loggers are used:

* fmpy's native proxy (``fmpy.logging.addLoggerProxy``) formats the variadic arguments with
  ``vsnprintf`` and calls a ctypes ``CFUNCTYPE`` callback here with the formatted message;
* a raw 6-argument ``CFUNCTYPE`` (environment, instance, status, category, format, first variadic
  argument) for one case that checks that the FMU passes the format ``"%s"`` and the message as the
  first variadic argument (on x86_64 System V, the first variadic pointer argument arrives where a sixth
  fixed pointer argument is expected).

Run as a script, it runs every case for one FMU and appends one JSON object per line to ``--out``
(flushed at once, so that the parent knows how far a child got when it dies of a signal):

  {"e": "case", "case"}                         a case starts
  {"e": "try", "case", "call"}                  just before an FMI call
  {"e": "res", "case", "call", "fn", "status", "expect", "ok", "why", "msg"}
  {"e": "check", "case", "what", "ok", "why"}   a check that is not the status of one call
  {"e": "recovery", "case", "reset", "fresh", "why"}
  {"e": "end", "case"}

Expectations of a call (``expect``):

* ``reject``  fmi2Error or fmi2Discard, and a message with status >= fmi2Discard received through the
              logger from this instance (containing the words in ``mentions``);
* ``silent``  fmi2Error or fmi2Discard; nothing to log through (NULL or foreign component);
* ``null``    fmi2Instantiate returns NULL (and logs why when it has a logger);
* ``ok``      fmi2OK (benign calls the standard allows, e.g. nvr = 0, fmi2Reset in any state);
* ``any``     any FMI status, no crash (e.g. deserializing a randomly corrupted FMU state).

Usage: conformance_lib.py --kind controller --fmu dist/marths_controller.fmu --other-fmu dist/marths_plant.fmu
                          --out results.jsonl [--skip case1,case2]
"""
from __future__ import annotations

import argparse
import ctypes
import json
import math
import random
import struct
import sys
import tempfile
import zipfile
from ctypes import (CFUNCTYPE, byref, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p,
                    create_string_buffer)
from pathlib import Path

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
STATUS_NAMES = {OK: "fmi2OK", WARNING: "fmi2Warning", DISCARD: "fmi2Discard", ERROR: "fmi2Error", FATAL: "fmi2Fatal"}
DT = 1.0 / 1024.0
CO_SIMULATION = 1
# fmi2StatusKind
DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, TERMINATED = range(4)

# The 34 functions of FMI 2.0 (25 common + 9 co-simulation).
FMI2_FUNCTIONS = (
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate", "fmi2FreeInstance",
    "fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate",
    "fmi2Reset", "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal",
    "fmi2SetInteger", "fmi2SetBoolean", "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate",
    "fmi2FreeFMUstate", "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
    "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus", "fmi2GetStringStatus",
)

P = c_void_p  # every pointer argument is declared void* so that NULL, arrays and foreign buffers all pass
SIGNATURES = {
    "fmi2GetTypesPlatform": (c_char_p, []),
    "fmi2GetVersion": (c_char_p, []),
    "fmi2SetDebugLogging": (c_int, [P, c_int, c_size_t, P]),
    "fmi2Instantiate": (P, [c_char_p, c_int, c_char_p, c_char_p, P, c_int, c_int]),
    "fmi2FreeInstance": (None, [P]),
    "fmi2SetupExperiment": (c_int, [P, c_int, c_double, c_double, c_int, c_double]),
    "fmi2EnterInitializationMode": (c_int, [P]),
    "fmi2ExitInitializationMode": (c_int, [P]),
    "fmi2Terminate": (c_int, [P]),
    "fmi2Reset": (c_int, [P]),
    "fmi2GetReal": (c_int, [P, P, c_size_t, P]),
    "fmi2GetInteger": (c_int, [P, P, c_size_t, P]),
    "fmi2GetBoolean": (c_int, [P, P, c_size_t, P]),
    "fmi2GetString": (c_int, [P, P, c_size_t, P]),
    "fmi2SetReal": (c_int, [P, P, c_size_t, P]),
    "fmi2SetInteger": (c_int, [P, P, c_size_t, P]),
    "fmi2SetBoolean": (c_int, [P, P, c_size_t, P]),
    "fmi2SetString": (c_int, [P, P, c_size_t, P]),
    "fmi2GetFMUstate": (c_int, [P, P]),
    "fmi2SetFMUstate": (c_int, [P, P]),
    "fmi2FreeFMUstate": (c_int, [P, P]),
    "fmi2SerializedFMUstateSize": (c_int, [P, P, P]),
    "fmi2SerializeFMUstate": (c_int, [P, P, P, c_size_t]),
    "fmi2DeSerializeFMUstate": (c_int, [P, P, c_size_t, P]),
    "fmi2GetDirectionalDerivative": (c_int, [P, P, c_size_t, P, c_size_t, P, P]),
    "fmi2SetRealInputDerivatives": (c_int, [P, P, c_size_t, P, P]),
    "fmi2GetRealOutputDerivatives": (c_int, [P, P, c_size_t, P, P]),
    "fmi2DoStep": (c_int, [P, c_double, c_double, c_int]),
    "fmi2CancelStep": (c_int, [P]),
    "fmi2GetStatus": (c_int, [P, c_int, P]),
    "fmi2GetRealStatus": (c_int, [P, c_int, P]),
    "fmi2GetIntegerStatus": (c_int, [P, c_int, P]),
    "fmi2GetBooleanStatus": (c_int, [P, c_int, P]),
    "fmi2GetStringStatus": (c_int, [P, c_int, P]),
}
assert tuple(SIGNATURES) == FMI2_FUNCTIONS

# Where each function may be called (the crate docs of marths-fmi2, after FMI 2.0 section 4.2.4).
STATES = ("Instantiated", "InitializationMode", "StepComplete", "StepFailed", "Terminated", "Error")
ALL = set(STATES)
READABLE = {"InitializationMode", "StepComplete", "StepFailed", "Terminated"}
WRITABLE = {"Instantiated", "InitializationMode", "StepComplete"}
STEPPED = {"StepComplete", "StepFailed", "Terminated"}
UNSUPPORTED = ("fmi2GetDirectionalDerivative", "fmi2SetRealInputDerivatives", "fmi2GetRealOutputDerivatives",
               "fmi2CancelStep", "fmi2GetStatus", "fmi2GetIntegerStatus", "fmi2GetStringStatus")
ALLOWED = {
    "fmi2SetDebugLogging": ALL, "fmi2FreeInstance": ALL, "fmi2Reset": ALL,
    "fmi2SetupExperiment": {"Instantiated"}, "fmi2EnterInitializationMode": {"Instantiated"},
    "fmi2ExitInitializationMode": {"InitializationMode"}, "fmi2Terminate": {"StepComplete", "StepFailed"},
    "fmi2GetReal": READABLE, "fmi2GetInteger": READABLE, "fmi2GetBoolean": READABLE, "fmi2GetString": READABLE,
    "fmi2SetReal": WRITABLE, "fmi2SetInteger": WRITABLE, "fmi2SetBoolean": WRITABLE, "fmi2SetString": WRITABLE,
    "fmi2GetFMUstate": ALL, "fmi2SetFMUstate": ALL, "fmi2FreeFMUstate": ALL, "fmi2SerializedFMUstateSize": ALL,
    "fmi2SerializeFMUstate": ALL, "fmi2DeSerializeFMUstate": ALL, "fmi2DoStep": {"StepComplete"},
    "fmi2GetRealStatus": STEPPED, "fmi2GetBooleanStatus": STEPPED,
    **{f: set() for f in UNSUPPORTED},
}
# Layer codes of the instance states in a serialized FMU state (crates/fmi2/src/state.rs).
STATE_CODES = {"Instantiated": 0, "InitializationMode": 1, "StepComplete": 2, "StepFailed": 3, "Terminated": 4,
               "Error": 5}
SERIALIZATION_MAGIC = b"marths-fmi2 FMU state"


# --------------------------------------------------------------------------- logging
class Message:
    __slots__ = ("env", "instance", "status", "category", "text", "format")

    def __init__(self, env, instance, status, category, text, fmt=None):
        self.env, self.instance, self.status, self.category, self.text, self.format = \
            env, instance, status, category, text, fmt

    def __repr__(self):
        return f"[{self.instance}] {STATUS_NAMES.get(self.status, self.status)} {self.category}: {self.text}"


LOG: list[Message] = []


def _dec(b) -> str:
    return b.decode("utf-8", "replace") if b else ""


def proxied_callbacks(logger, env=None):
    """An fmi2CallbackFunctions struct whose logger calls ``logger(env, instance, status, category, message)``
    through fmpy's native proxy (``addLoggerProxy``, which formats the variadic arguments), with fmpy's
    calloc and free and ``env`` as componentEnvironment. Returns (struct, the ctypes callback objects), the
    latter to be kept alive as long as an instance may call them."""
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy

    keep = (fmi2CallbackLoggerTYPE(logger), fmi2CallbackAllocateMemoryTYPE(calloc),
            fmi2CallbackFreeMemoryTYPE(free))
    callbacks = fmi2CallbackFunctions()
    callbacks.logger, callbacks.allocateMemory, callbacks.freeMemory = keep
    if env is not None:
        callbacks.componentEnvironment = env
    addLoggerProxy(byref(callbacks))
    return callbacks, keep


class Callbacks:
    """fmi2CallbackFunctions structs: ``proxied`` (fmpy's formatting proxy -> Python), ``raw`` (6-argument
    callback that records the format), ``no_logger`` (logger NULL). The FMU copies the struct, and the
    ctypes objects live as long as this object."""

    ENV = 0x5EED  # componentEnvironment: must come back unchanged in every logger call

    def __init__(self):
        from fmpy.fmi2 import fmi2CallbackFunctions

        def logger(env, instance, status, category, message):
            LOG.append(Message(env, _dec(instance), status, _dec(category), _dec(message)))

        raw_type = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p, c_char_p)

        def raw_logger(env, instance, status, category, fmt, arg):
            LOG.append(Message(env, _dec(instance), status, _dec(category), _dec(arg), _dec(fmt)))

        self.proxied, self._keep = proxied_callbacks(logger, env=self.ENV)
        self._raw = raw_type(raw_logger)
        self.raw = self._copy(fmi2CallbackFunctions, ctypes.cast(self._raw, c_void_p).value)
        self.no_logger = self._copy(fmi2CallbackFunctions, None)

    def _copy(self, struct_type, logger):
        """A copy of ``proxied`` with another logger (the first field)."""
        s = struct_type()
        ctypes.memmove(ctypes.addressof(s), ctypes.addressof(self.proxied), ctypes.sizeof(s))
        c_void_p.from_address(ctypes.addressof(s)).value = logger
        return s


# --------------------------------------------------------------------------- the library
class Api:
    def __init__(self, so_path: Path):
        self.dll = ctypes.CDLL(str(so_path))  # RTLD_LOCAL: two FMUs' libraries do not mix
        self.f = {}
        for name, (restype, argtypes) in SIGNATURES.items():
            fn = getattr(self.dll, name)
            fn.restype, fn.argtypes = restype, argtypes
            self.f[name] = fn

    def __getattr__(self, name):
        return self.f[name]


def uints(*vrs):
    return (c_uint * len(vrs))(*vrs)


def doubles(*xs):
    return (c_double * len(xs))(*xs)


def ints(*xs):
    return (c_int * len(xs))(*xs)


def strings(*xs):
    return (c_char_p * len(xs))(*[x if x is None else x.encode() for x in xs])


class Fmu:
    """One unpacked FMU: library, GUID, resources URI, variables."""

    def __init__(self, fmu_path: Path, workdir: Path):
        from fmpy.model_description import read_model_description
        self.path = Path(fmu_path)
        self.md = read_model_description(str(fmu_path))
        self.guid = self.md.guid
        self.identifier = self.md.coSimulation.modelIdentifier
        self.dir = Path(workdir) / self.identifier
        with zipfile.ZipFile(fmu_path) as z:
            z.extractall(self.dir)
        self.api = Api(self.dir / "binaries" / "linux64" / f"{self.identifier}.so")
        self.resources = (self.dir / "resources").as_uri()
        self.vars = {v.name: v for v in self.md.modelVariables}

    def names(self, causality=None, type_=None):
        types = {"Integer": ("Integer", "Enumeration")}.get(type_, (type_,))
        return [v.name for v in self.md.modelVariables
                if (causality is None or v.causality == causality) and (type_ is None or v.type in types)]

    def vr(self, name):
        return self.vars[name].valueReference

    def instantiate(self, name: str, callbacks, logging_on=False):
        return self.api.fmi2Instantiate(name.encode(), CO_SIMULATION, self.guid.encode(), self.resources.encode(),
                                        byref(callbacks), 0, int(logging_on))


# --------------------------------------------------------------------------- the cases
def kind_config(kind: str) -> dict:
    """Per-FMU data: valid inputs, the valid run's parameters, the out-of-range parameter values (each must
    be rejected by fmi2Set* or at the latest by fmi2ExitInitializationMode), how StepFailed and Error are
    reached naturally."""
    if kind == "controller":
        return dict(
            inputs={"x_target_1": 0.5, "x_target_2": -0.25, "x_meas_1": 0.4, "x_meas_2": -0.2},
            outputs=("u_1", "u_2", "x_hat_1", "x_hat_2", "gamma", "tau_1"),
            out_of_range=[
                [("gamma_factor", 1.0)], [("gamma_factor", 0.5)], [("gamma_factor", -2.0)],
                [("pe_order", 9)], [("pe_order", -1)], [("mode", 7)], [("mode", -1)],
                [("w1_1_a0", -0.01)], [("w1_2_a0", -0.01)],  # unstable W1
                [("w2_1_d1", -0.04)], [("w2_2_d1", -0.028)],  # W2 with a pole in the right half plane
                [("w2_1_c1", -0.057)],  # non-minimum-phase W2
                [("sample_time", 0.0)], [("sample_time", -DT)], [("target_sample_time", -DT)],
                [("pe_delay_1", -0.001)], [("lqg_feedforward", 1.5)], [("delay_band", -1.0)],
                [("plant_h1_pole_1", 5.0)],  # unstable design plant
                [("plant_frame_pole_im", 0.0)], [("plant_h11_gain", 0.0)],
            ],
            # the design fails at fmi2ExitInitializationMode -> state Error
            error_state=[("w1_1_a0", -0.01)],
            wrong_step=1.5 * DT,  # not a whole number of sample_time: rejected, the instance unchanged
        )
    if kind == "plant":
        return dict(
            inputs={"u_1": 1.0, "u_2": -0.5},
            outputs=("x_meas_1", "x_meas_2", "x_est", "theta_est", "f_x", "m_j7", "m_j6", "v_1", "v_2"),
            out_of_range=[
                [("noise_std", -0.01)], [("noise_std", -1.0)], [("noise_sample_time", 0.0)],
                [("noise_sample_time", -DT)], [("force_sample_time", 0.0)], [("plant_seed", -1)],
                [("noise_seed", -1)], [("estimator", 2)], [("estimator", -1)], [("estimator_q", -1.0)],
                [("estimator", 1), ("estimator_q", 0.0)],
                [("unc_h1_zeros", 0.5)], [("unc_h1_poles", 0.5)], [("unc_h2", 0.5)], [("unc_frame", 0.5)],
                [("unc_frame", 0.9)], [("unc_h2", -0.1)],
                [("plant_h1_pole_1", 5.0)], [("plant_h2_pole_2", 0.0)], [("plant_frame_pole_re", 1.0)],
                [("plant_frame_pole_im", -3.0)], [("plant_h22_gain", 0.0)],
                [("uncertain", True), ("plant_h1_pole_1", 5.0)],
            ],
            error_state=[("plant_h1_pole_1", 5.0)],
            wrong_step=None,  # the plant accepts any step size
        )
    if kind == "structure":
        return dict(
            inputs={"ag": 1.0, "f_x": 10.0, "m_j7": 1.0, "m_j6": -1.0},
            outputs=("x_target_1", "x_target_2", "x", "theta", "x2", "theta2", "x3", "theta3", "ag_applied"),
            out_of_range=[
                [("integration_step", 0.0)], [("integration_step", -DT)], [("ground_motion_scale", -0.4)],
                [("ground_motion", "no-such-record")], [("ground_motion", "/nonexistent/record.csv")],
                [("ground_motion", "%s%s%n%n")],  # a '%' must never reach a printf format
                [("ground_motion", "BAD_CSV")],  # replaced by a path to a non-numeric CSV
                [("ground_motion", "NON_MONOTONIC_CSV")],  # replaced by a path to a CSV going back in time
                [("ground_motion", "EMPTY_CSV")],
            ],
            error_state=[("ground_motion", "no-such-record")],
            wrong_step=1.5 * DT,  # not a whole number of integration_step: rejected, the instance unchanged
        )
    # The FMUs that `marths design --plant data/rigs/three.toml --out DIR` writes (three actuators).
    if kind == "rig_controller":
        return dict(
            inputs={"x_target_1": 0.5, "x_target_2": -0.25, "x_target_3": 0.1,
                    "x_meas_1": 0.4, "x_meas_2": -0.2, "x_meas_3": 0.05},
            outputs=("u_1", "u_2", "u_3", "x_hat_1", "gamma", "tau_3"),
            out_of_range=[
                [("gamma_factor", 1.0)], [("gamma_factor", -2.0)], [("pe_order", 9)], [("mode", 7)],
                [("w1_1_a0", -0.01)], [("w1_3_a0", -0.01)], [("w2_2_d1", -0.04)], [("w2_3_c1", -0.05)],
                [("sample_time", 0.0)], [("target_sample_time", -DT)], [("pe_delay_3", -0.001)],
                [("lqg_feedforward", 1.5)], [("delay_band", -1.0)], [("startup_time", -1.0)],
            ],
            error_state=[("w1_1_a0", -0.01)],
            wrong_step=1.5 * DT,
        )
    if kind == "rig_plant":
        return dict(
            inputs={"u_1": 1.0, "u_2": -0.5, "u_3": 0.25},
            outputs=("x_meas_1", "x_meas_2", "x_meas_3"),
            out_of_range=[
                [("noise_std", -0.01)], [("plant_seed", -1)], [("noise_seed", -1)], [("uncertainty", -0.1)],
                [("uncertainty", 0.6)], [("uncertain", True), ("uncertainty", 0.5), ("plant_seed", RIG_PLANT_UNSTABLE_SEED)],
            ],
            # a sampled plant that is not stable is refused at fmi2ExitInitializationMode
            error_state=[("uncertain", True), ("uncertainty", 0.5), ("plant_seed", RIG_PLANT_UNSTABLE_SEED)],
            wrong_step=1.5 * DT,
        )
    raise ValueError(kind)


# The plant seed whose sample of data/rigs/three.toml at uncertainty 0.5 has an unstable pole
# (fmu-plant/tests/rig_plant.rs finds it the same way): the rig plant's natural Error state.
RIG_PLANT_UNSTABLE_SEED = 7


class Harness:
    def __init__(self, kind: str, fmu: Fmu, other: Fmu | None, out, workdir: Path):
        self.kind, self.fmu, self.other, self.out, self.workdir = kind, fmu, other, out, Path(workdir)
        self.api = fmu.api
        self.cfg = kind_config(kind)
        self.cb = Callbacks()
        self.case = None
        self.serial = 0
        self.error_table_done = False

    # ---- output
    def emit(self, **record):
        record.setdefault("case", self.case)
        self.out.write(json.dumps(record) + "\n")
        self.out.flush()

    def check(self, what: str, ok: bool, why: str = ""):
        self.emit(e="check", what=what, ok=bool(ok), why=why)
        return ok

    # ---- calls
    def call(self, label, fn, *args, expect="reject", inst=None, mentions=(), logged=True):
        """Calls ``fn`` and records the result against ``expect`` (see the module docs)."""
        self.emit(e="try", call=label, fn=fn)
        n0 = len(LOG)
        rv = self.api.f[fn](*args)
        msgs = LOG[n0:]
        if fn == "fmi2Instantiate":
            status = None if rv is None else "instance"
        elif fn == "fmi2FreeInstance":
            status = None
        else:
            status = rv
        ok, why = True, ""
        problems = [m for m in msgs if m.status >= DISCARD and (inst is None or m.instance == inst)]
        bad_env = [m for m in msgs if m.env != Callbacks.ENV]
        if bad_env:
            ok, why = False, f"componentEnvironment not passed back: {bad_env[0].env!r}"
        if fn not in ("fmi2Instantiate", "fmi2FreeInstance") and status not in STATUS_NAMES:
            ok, why = False, f"returned {status}, which is not an fmi2Status"
        elif expect in ("reject", "silent"):
            if status not in (ERROR, DISCARD):
                ok, why = False, f"returned {STATUS_NAMES.get(status, status)}, expected fmi2Error or fmi2Discard"
            elif expect == "reject" and logged and not problems:
                ok, why = False, f"returned {STATUS_NAMES[status]} without an error message through the logger"
            elif expect == "reject" and logged:
                text = " | ".join(m.text for m in problems)
                missing = [w for w in mentions if w not in text]
                if missing:
                    ok, why = False, f"the message does not mention {missing}: {text}"
        elif expect == "null":
            if rv is not None:
                ok, why = False, "fmi2Instantiate returned an instance, expected NULL"
                self.api.fmi2FreeInstance(rv)
            elif logged and not problems:
                ok, why = False, "fmi2Instantiate returned NULL without an error message"
        elif expect == "any":
            if status == FATAL:
                ok, why = False, "fmi2Fatal: the model panicked (caught by the layer, but a panic is a bug)"
        elif expect == "ok":
            if fn == "fmi2Instantiate":
                ok, why = (rv is not None), ("" if rv is not None else "fmi2Instantiate returned NULL")
            elif fn != "fmi2FreeInstance" and status != OK:
                ok, why = False, f"returned {STATUS_NAMES.get(status, status)}, expected fmi2OK ({problems[:1]})"
        self.emit(e="res", call=label, fn=fn, status=status, expect=expect, ok=ok, why=why,
                  msg=problems[0].text[:300] if problems else (msgs[0].text[:300] if msgs else ""))
        return rv

    # ---- valid driving (not counted as conformance calls)
    def new(self, tag="i", callbacks=None):
        self.serial += 1
        name = f"{self.kind}-{self.case}-{tag}{self.serial}"
        c = self.fmu.instantiate(name, callbacks or self.cb.proxied)
        if c is None:
            raise RuntimeError(f"fmi2Instantiate({name}) returned NULL: {LOG[-3:]}")
        return c, name

    def set_value(self, c, name, value):
        v = self.fmu.vars[name]
        vr = uints(v.valueReference)
        if v.type == "Real":
            return self.api.fmi2SetReal(c, vr, 1, doubles(float(value)))
        if v.type in ("Integer", "Enumeration"):
            return self.api.fmi2SetInteger(c, vr, 1, ints(int(value)))
        if v.type == "Boolean":
            return self.api.fmi2SetBoolean(c, vr, 1, ints(int(bool(value))))
        return self.api.fmi2SetString(c, vr, 1, strings(str(value)))

    def get_reals(self, c, names):
        buf = (c_double * len(names))()
        s = self.api.fmi2GetReal(c, uints(*[self.fmu.vr(n) for n in names]), len(names), buf)
        return s, list(buf)

    def expect_ok(self, what, status):
        if status != OK:
            raise RuntimeError(f"{what} returned {STATUS_NAMES.get(status, status)}: {LOG[-3:]}")

    def drive(self, c, state):
        """Brings a fresh (or reset) instance to ``state`` by valid calls (time DT in the stepped states)."""
        a = self.api
        if state == "Instantiated":
            return
        if state == "Error":
            return self.to_error(c)
        self.expect_ok("fmi2SetupExperiment", a.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
        self.expect_ok("fmi2EnterInitializationMode", a.fmi2EnterInitializationMode(c))
        if state == "InitializationMode":
            return
        self.expect_ok("fmi2ExitInitializationMode", a.fmi2ExitInitializationMode(c))
        self.set_inputs(c)
        self.expect_ok("fmi2DoStep", a.fmi2DoStep(c, 0.0, DT, 1))
        if state == "StepComplete":
            return
        if state == "StepFailed":
            return self.to_step_failed(c)
        if state == "Terminated":
            return self.expect_ok("fmi2Terminate", a.fmi2Terminate(c))
        raise ValueError(state)

    def set_inputs(self, c):
        for n, x in self.cfg["inputs"].items():
            self.expect_ok(f"fmi2SetReal({n})", self.set_value(c, n, x))

    def to_step_failed(self, c):
        # A wrong step size is a bad argument that changes nothing, so StepFailed comes from a crafted state.
        self.crafted_state(c, "StepFailed")

    def to_error(self, c):
        """Error state: parameters that only fmi2ExitInitializationMode can reject (falls back to a
        crafted FMU state when the FMU accepts them)."""
        a = self.api
        self.expect_ok("fmi2SetupExperiment", a.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
        accepted = all(self.set_value(c, n, self.resolve(x)) == OK for n, x in self.cfg["error_state"])
        self.expect_ok("fmi2EnterInitializationMode", a.fmi2EnterInitializationMode(c))
        if accepted and a.fmi2ExitInitializationMode(c) == ERROR:
            return
        if not accepted:
            self.expect_ok("fmi2ExitInitializationMode", a.fmi2ExitInitializationMode(c))
        self.expect_ok("fmi2DoStep", a.fmi2DoStep(c, 0.0, DT, 1))
        self.check("error state reached by a failing fmi2ExitInitializationMode", False,
                   f"{self.cfg['error_state']} was accepted; using a crafted FMU state")
        self.crafted_state(c, "Error")

    def serialize(self, c, state_ptr):
        a = self.api
        size = c_size_t()
        self.expect_ok("fmi2SerializedFMUstateSize", a.fmi2SerializedFMUstateSize(c, state_ptr, byref(size)))
        buf = create_string_buffer(size.value)
        self.expect_ok("fmi2SerializeFMUstate", a.fmi2SerializeFMUstate(c, state_ptr, buf, size.value))
        return buf.raw

    def state_code_offset(self, data: bytes) -> int:
        """Offset of the instance-state code in a serialized state (crates/fmi2/src/instance.rs)."""
        assert data.startswith(SERIALIZATION_MAGIC), data[:30]
        off = len(SERIALIZATION_MAGIC) + 8  # + format version
        for _ in range(2):  # model identifier, GUID
            (n,) = struct.unpack_from("<Q", data, off)
            off += 8 + n
        return off

    def crafted_state(self, c, state):
        """Moves an instance in StepComplete to ``state`` through fmi2SetFMUstate of a serialized state
        whose state code was patched (for states that valid calls cannot reach on this FMU)."""
        a = self.api
        st = c_void_p()
        self.expect_ok("fmi2GetFMUstate", a.fmi2GetFMUstate(c, byref(st)))
        data = bytearray(self.serialize(c, st))
        off = self.state_code_offset(bytes(data))
        struct.pack_into("<Q", data, off, STATE_CODES[state])
        st2 = c_void_p()
        buf = create_string_buffer(bytes(data), len(data))
        self.expect_ok("fmi2DeSerializeFMUstate", a.fmi2DeSerializeFMUstate(c, buf, len(data), byref(st2)))
        self.expect_ok("fmi2SetFMUstate", a.fmi2SetFMUstate(c, st2))
        for s in (st, st2):
            self.expect_ok("fmi2FreeFMUstate", a.fmi2FreeFMUstate(c, byref(s)))

    def valid_run(self, c, steps=3):
        """setup, init, ``steps`` steps with inputs, finite outputs, terminate: None if fine, else why."""
        a = self.api
        try:
            self.expect_ok("fmi2SetupExperiment", a.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
            self.expect_ok("fmi2EnterInitializationMode", a.fmi2EnterInitializationMode(c))
            self.expect_ok("fmi2ExitInitializationMode", a.fmi2ExitInitializationMode(c))
            for k in range(steps):
                self.set_inputs(c)
                s, y = self.get_reals(c, self.cfg["outputs"])
                self.expect_ok("fmi2GetReal", s)
                if not all(math.isfinite(v) for v in y):
                    return f"non-finite outputs {y} at step {k}"
                self.expect_ok(f"fmi2DoStep({k})", a.fmi2DoStep(c, k * DT, DT, 1))
            self.expect_ok("fmi2Terminate", a.fmi2Terminate(c))
        except RuntimeError as e:
            return str(e)
        return None

    def recover(self, c):
        """After a case: fmi2Reset on the same instance (if any) and a valid run; a fresh instance and a
        valid run."""
        why = []
        reset_ok = None
        if c is not None:
            s = self.api.fmi2Reset(c)
            r = None if s == OK else f"fmi2Reset returned {s}"
            r = r or self.valid_run(c)
            reset_ok = r is None
            if r:
                why.append(f"after fmi2Reset: {r}")
            self.api.fmi2FreeInstance(c)
        f, _ = self.new("fresh")
        r = self.valid_run(f)
        self.api.fmi2FreeInstance(f)
        if r:
            why.append(f"fresh instance: {r}")
        self.emit(e="recovery", reset=reset_ok, fresh=r is None, why="; ".join(why))

    def resolve(self, value):
        """Placeholders for files the structure case needs."""
        if value in ("BAD_CSV", "NON_MONOTONIC_CSV", "EMPTY_CSV"):
            p = self.workdir / f"{value.lower()}.csv"
            p.write_text({"BAD_CSV": "time_s,accel_m_per_s2\n0.0,0.0\n0.01,abc\n",
                          "NON_MONOTONIC_CSV": "time_s,accel_m_per_s2\n0.0,0.0\n0.02,0.1\n0.01,0.2\n",
                          "EMPTY_CSV": ""}[value])
            return str(p)
        return value

    # ---- one call of each function with valid arguments, in whatever state the instance is
    def valid_args(self, fn, c):
        """Arguments that would be valid in a state where ``fn`` is allowed (the scratch buffers are kept
        alive in ``self._keep``)."""
        fmu = self.fmu
        real_in = fmu.vr(next(iter(self.cfg["inputs"])))
        real_out = fmu.vr(self.cfg["outputs"][0])

        def first(type_, causality=None):
            names = fmu.names(causality, type_)
            return fmu.vr(names[0]) if names else real_in

        k = self._keep = []

        def keep(x):
            k.append(x)
            return x

        st = c_void_p()
        return {
            "fmi2SetupExperiment": (c, 0, 0.0, 0.0, 0, 0.0),
            "fmi2EnterInitializationMode": (c,),
            "fmi2ExitInitializationMode": (c,),
            "fmi2Terminate": (c,),
            "fmi2GetReal": (c, keep(uints(real_out)), 1, keep(doubles(0.0))),
            "fmi2GetInteger": (c, keep(uints(first("Integer"))), 1, keep(ints(0))),
            "fmi2GetBoolean": (c, keep(uints(first("Boolean"))), 1, keep(ints(0))),
            "fmi2GetString": (c, keep(uints(first("String"))), 1, keep((c_char_p * 1)())),
            "fmi2SetReal": (c, keep(uints(real_in)), 1, keep(doubles(0.25))),
            "fmi2SetInteger": (c, keep(uints(first("Integer", "parameter"))), 1, keep(ints(1))),
            "fmi2SetBoolean": (c, keep(uints(first("Boolean", "parameter"))), 1, keep(ints(0))),
            "fmi2SetString": (c, keep(uints(first("String", "parameter"))), 1, keep(strings(""))),
            "fmi2DoStep": (c, DT, DT, 1),
            "fmi2GetRealStatus": (c, LAST_SUCCESSFUL_TIME, keep(doubles(0.0))),
            "fmi2GetBooleanStatus": (c, TERMINATED, keep(ints(0))),
            "fmi2GetDirectionalDerivative": (c, keep(uints(real_out)), 1, keep(uints(real_in)), 1,
                                             keep(doubles(1.0)), keep(doubles(0.0))),
            "fmi2SetRealInputDerivatives": (c, keep(uints(real_in)), 1, keep(ints(1)), keep(doubles(1.0))),
            "fmi2GetRealOutputDerivatives": (c, keep(uints(real_out)), 1, keep(ints(1)), keep(doubles(0.0))),
            "fmi2CancelStep": (c,),
            "fmi2GetStatus": (c, DO_STEP_STATUS, keep(ints(0))),
            "fmi2GetIntegerStatus": (c, DO_STEP_STATUS, keep(ints(0))),
            "fmi2GetStringStatus": (c, PENDING_STATUS, keep((c_char_p * 1)())),
            "fmi2GetFMUstate": (c, keep(byref(st))),
        }[fn]

    # ================================================================== cases
    def case_wrong_state(self):
        """Every function in every state where it is not allowed: fmi2Error, a message naming the function
        and the state, and the instance stays in its state (an allowed call still works afterwards)."""
        for state in STATES:
            c, name = self.new(state[:4])
            self.drive(c, state)
            for fn in FMI2_FUNCTIONS:
                if fn not in ALLOWED or state in ALLOWED[fn]:
                    continue
                mentions = (fn,) if fn in UNSUPPORTED else (fn, state)
                self.call(f"{fn} in {state}", fn, *self.valid_args(fn, c), inst=name, mentions=mentions)
            a = self.api
            # the state did not change: a call allowed there still works
            probe = {
                "Instantiated": ("fmi2SetupExperiment", (c, 0, 0.0, 0.0, 0, 0.0)),
                "InitializationMode": ("fmi2ExitInitializationMode", (c,)),
                "StepComplete": ("fmi2DoStep", (c, DT, DT, 1)),
                "StepFailed": ("fmi2Terminate", (c,)),
                "Terminated": ("fmi2GetReal", self.valid_args("fmi2GetReal", c)),
                "Error": ("fmi2Reset", (c,)),
            }[state]
            self.call(f"{probe[0]} still allowed in {state}", probe[0], *probe[1], expect="ok", inst=name)
            if state == "Error":
                self.error_table_done = True
            self.recover(c)

    def case_null_component(self):
        """NULL, a zeroed buffer and another FMU's instance as the component: fmi2Error, never a crash."""
        zeros = create_string_buffer(512)
        handles = [("NULL", None), ("zeroed buffer", ctypes.addressof(zeros))]
        other_c = None
        if self.other is not None:
            other_c = self.other.instantiate(f"other-{self.kind}", self.cb.proxied)
            handles.append((f"a {self.other.identifier} instance", other_c))
        for label, h in handles:
            for fn in FMI2_FUNCTIONS:
                if fn in ("fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2Instantiate"):
                    continue
                if fn == "fmi2FreeInstance":
                    self.call(f"{fn}({label})", fn, h, expect="ok")  # ignored: no crash, nothing freed
                    continue
                args = self.full_args(fn, h)
                self.call(f"{fn}({label})", fn, *args, expect="silent")
        if other_c is not None:
            s = self.other.api.fmi2Reset(other_c)
            self.check(f"the {self.other.identifier} instance survived {self.fmu.identifier}'s calls", s == OK,
                       f"its fmi2Reset returned {s}")
            self.other.api.fmi2FreeInstance(other_c)
        self.recover(None)

    def full_args(self, fn, c):
        """Valid arguments for every component-taking function (FMU-state functions get a state pointer)."""
        if fn in ("fmi2Reset", "fmi2SetDebugLogging"):
            return (c,) if fn == "fmi2Reset" else (c, 1, 0, None)
        if fn in ("fmi2SetFMUstate",):
            return (c, None)
        if fn == "fmi2FreeFMUstate":
            self._st = c_void_p()
            return (c, byref(self._st))
        if fn == "fmi2SerializedFMUstateSize":
            self._size = c_size_t()
            return (c, None, byref(self._size))
        if fn == "fmi2SerializeFMUstate":
            self._buf = create_string_buffer(64)
            return (c, None, self._buf, 64)
        if fn == "fmi2DeSerializeFMUstate":
            self._buf = create_string_buffer(64)
            self._st = c_void_p()
            return (c, self._buf, 64, byref(self._st))
        return self.valid_args(fn, c)

    def case_null_arrays(self):
        """NULL vr or value arrays with nvr > 0 (rejected) and nvr = 0 (a no-op that succeeds)."""
        c, name = self.new()
        a = self.api
        self.drive(c, "StepComplete")
        fmu = self.fmu
        sample = {"Real": fmu.vr(self.cfg["outputs"][0])}
        for t in ("Integer", "Boolean", "String"):
            names = fmu.names(None, t)
            sample[t] = fmu.vr(names[0]) if names else None
        for t, vr in sample.items():
            if vr is None:
                continue
            get, set_ = f"fmi2Get{t}", f"fmi2Set{t}"
            val = {"Real": doubles(0.0, 0.0), "Integer": ints(0, 0), "Boolean": ints(0, 0),
                   "String": (c_char_p * 2)()}[t]
            vrs = uints(vr, vr)
            self.call(f"{get}(vr=NULL, nvr=2)", get, c, None, 2, val, inst=name, mentions=(get,))
            self.call(f"{get}(value=NULL, nvr=2)", get, c, vrs, 2, None, inst=name, mentions=(get,))
            self.call(f"{get}(NULL, 1, NULL)", get, c, None, 1, None, inst=name)
            self.call(f"{get}(NULL, 0, NULL)", get, c, None, 0, None, expect="ok", inst=name)
            self.call(f"{set_}(vr=NULL, nvr=2)", set_, c, None, 2, val, inst=name, mentions=(set_,))
            self.call(f"{set_}(value=NULL, nvr=2)", set_, c, vrs, 2, None, inst=name, mentions=(set_,))
            self.call(f"{set_}(NULL, 0, NULL)", set_, c, None, 0, None, expect="ok", inst=name)
            # misaligned arrays
            raw = create_string_buffer(64)
            odd = ctypes.addressof(raw) + 1
            self.call(f"{get}(misaligned vr)", get, c, odd, 1, val, inst=name)
        # a NULL string inside a string array
        s_names = fmu.names("parameter", "String")
        if s_names:
            c2, n2 = self.new()
            self.call("fmi2SetString(value[0] = NULL)", "fmi2SetString", c2, uints(fmu.vr(s_names[0])), 1,
                      (c_char_p * 1)(None), inst=n2)
            self.call("fmi2SetString(non-UTF-8)", "fmi2SetString", c2, uints(fmu.vr(s_names[0])), 1,
                      (c_char_p * 1)(b"\xff\xfe\xc3"), inst=n2)
            a.fmi2FreeInstance(c2)
        # NULL out-parameters of the status and state functions
        self.call("fmi2GetRealStatus(value=NULL)", "fmi2GetRealStatus", c, LAST_SUCCESSFUL_TIME, None, inst=name)
        self.call("fmi2GetBooleanStatus(value=NULL)", "fmi2GetBooleanStatus", c, TERMINATED, None, inst=name)
        self.call("fmi2GetFMUstate(NULL)", "fmi2GetFMUstate", c, None, inst=name)
        self.call("fmi2FreeFMUstate(NULL)", "fmi2FreeFMUstate", c, None, inst=name)
        null_state = c_void_p()
        self.call("fmi2FreeFMUstate(&NULL)", "fmi2FreeFMUstate", c, byref(null_state), expect="ok", inst=name)
        st = c_void_p()
        self.expect_ok("fmi2GetFMUstate", a.fmi2GetFMUstate(c, byref(st)))
        self.call("fmi2SerializedFMUstateSize(size=NULL)", "fmi2SerializedFMUstateSize", c, st, None, inst=name)
        self.call("fmi2SerializeFMUstate(buffer=NULL)", "fmi2SerializeFMUstate", c, st, None, 4096, inst=name)
        self.call("fmi2DeSerializeFMUstate(bytes=NULL, size=100)", "fmi2DeSerializeFMUstate", c, None, 100,
                  byref(c_void_p()), inst=name)
        data = self.serialize(c, st)
        buf = create_string_buffer(data, len(data))
        self.call("fmi2DeSerializeFMUstate(state=NULL)", "fmi2DeSerializeFMUstate", c, buf, len(data), None,
                  inst=name)
        self.expect_ok("fmi2FreeFMUstate", a.fmi2FreeFMUstate(c, byref(st)))
        # fmi2SetDebugLogging
        self.call("fmi2SetDebugLogging(categories=NULL, n=2)", "fmi2SetDebugLogging", c, 1, 2, None, inst=name)
        self.call("fmi2SetDebugLogging(categories[0]=NULL)", "fmi2SetDebugLogging", c, 1, 1,
                  (c_char_p * 1)(None), inst=name)
        self.call("fmi2SetDebugLogging(n=0, NULL)", "fmi2SetDebugLogging", c, 0, 0, None, expect="ok", inst=name)
        # the unsupported functions with NULL arrays
        self.call("fmi2GetDirectionalDerivative(NULLs)", "fmi2GetDirectionalDerivative", c, None, 3, None, 3,
                  None, None, inst=name)
        self.call("fmi2SetRealInputDerivatives(NULLs)", "fmi2SetRealInputDerivatives", c, None, 2, None, None,
                  inst=name)
        self.call("fmi2GetRealOutputDerivatives(NULLs)", "fmi2GetRealOutputDerivatives", c, None, 2, None, None,
                  inst=name)
        self.recover(c)

    def case_unknown_vr(self):
        """Unknown value references, variables of another type, outputs and calculated parameters set, and a
        mixed array whose valid part must not be applied."""
        c, name = self.new()
        a = self.api
        fmu = self.fmu
        for state in ("Instantiated", "StepComplete"):
            if state == "StepComplete":
                self.drive(c, "StepComplete")
            for bad in (9999, 0xFFFFFFFF, 0x80000000):
                for t, buf in (("Real", doubles(0.0)), ("Integer", ints(0)), ("Boolean", ints(0)),
                               ("String", (c_char_p * 1)(b"x"))):
                    if state == "StepComplete":
                        self.call(f"fmi2Get{t}(vr={bad})", f"fmi2Get{t}", c, uints(bad), 1,
                                  (type(buf))() if t != "String" else (c_char_p * 1)(), inst=name,
                                  mentions=(str(bad),))
                    self.call(f"fmi2Set{t}(vr={bad}) in {state}", f"fmi2Set{t}", c, uints(bad), 1, buf, inst=name,
                              mentions=(str(bad),))
        # wrong type: a Real variable through the other getters and setters, and the others through GetReal
        real = fmu.vr(self.cfg["outputs"][0])
        real_in = fmu.vr(next(iter(self.cfg["inputs"])))
        for t, buf in (("Integer", ints(0)), ("Boolean", ints(0)), ("String", (c_char_p * 1)())):
            self.call(f"fmi2Get{t}(Real variable)", f"fmi2Get{t}", c, uints(real), 1, buf, inst=name)
        self.call("fmi2SetInteger(Real input)", "fmi2SetInteger", c, uints(real_in), 1, ints(1), inst=name)
        self.call("fmi2SetBoolean(Real input)", "fmi2SetBoolean", c, uints(real_in), 1, ints(1), inst=name)
        self.call("fmi2SetString(Real input)", "fmi2SetString", c, uints(real_in), 1, strings("1"), inst=name)
        for t in ("Integer", "Boolean", "String"):
            for n in fmu.names(None, t)[:1]:
                self.call(f"fmi2GetReal({t} variable {n})", "fmi2GetReal", c, uints(fmu.vr(n)), 1, doubles(0.0),
                          inst=name)
        # outputs and calculated parameters are never set
        for n in fmu.names("output", "Real")[:2] + fmu.names("calculatedParameter", "Real")[:2]:
            self.call(f"fmi2SetReal(output/calculated {n})", "fmi2SetReal", c, uints(fmu.vr(n)), 1, doubles(1.0),
                      inst=name, mentions=(n,))
        # fixed parameters after initialisation
        for n in fmu.names("parameter", "Real")[:2]:
            self.call(f"fmi2SetReal(fixed parameter {n} after init)", "fmi2SetReal", c, uints(fmu.vr(n)), 1,
                      doubles(float(fmu.vars[n].start)), inst=name, mentions=(n,))
        # a mixed array: [valid input, unknown] must be rejected as a whole
        s, before = self.get_reals(c, [next(iter(self.cfg["inputs"]))])
        self.call("fmi2SetReal([valid input, 9999])", "fmi2SetReal", c, uints(real_in, 9999), 2, doubles(123.5, 1.0),
                  inst=name)
        s, after = self.get_reals(c, [next(iter(self.cfg["inputs"]))])
        self.check("a rejected fmi2SetReal array changes nothing", before == after, f"{before} -> {after}")
        self.recover(c)

    def case_nonfinite(self):
        """NaN and +-inf for every Real input (before and after initialisation) and every Real parameter:
        rejected, and the value is unchanged."""
        c, name = self.new()
        fmu = self.fmu
        bad_values = (("NaN", math.nan), ("+inf", math.inf), ("-inf", -math.inf))
        params = fmu.names("parameter", "Real")
        inputs = fmu.names("input", "Real")
        for n in params + inputs:
            for label, x in bad_values:
                self.call(f"fmi2SetReal({n} = {label})", "fmi2SetReal", c, uints(fmu.vr(n)), 1, doubles(x), inst=name,
                          mentions=(n,))
        self.expect_ok("fmi2SetupExperiment", self.api.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
        self.expect_ok("fmi2EnterInitializationMode", self.api.fmi2EnterInitializationMode(c))
        s, values = self.get_reals(c, params + inputs)
        changed = [(n, v) for n, v in zip(params + inputs, values) if v != float(fmu.vars[n].start)]
        self.check("rejected non-finite values change nothing", s == OK and not changed, f"status {s}, {changed}")
        self.expect_ok("fmi2ExitInitializationMode", self.api.fmi2ExitInitializationMode(c))
        for n in inputs:
            for label, x in bad_values:
                self.call(f"fmi2SetReal({n} = {label}) after init", "fmi2SetReal", c, uints(fmu.vr(n)), 1, doubles(x),
                          inst=name, mentions=(n,))
        self.set_inputs(c)
        self.check("stepping after rejected inputs", self.api.fmi2DoStep(c, 0.0, DT, 1) == OK, str(LOG[-1:]))
        self.recover(c)

    def case_out_of_range(self):
        """Out-of-range parameter values: rejected by fmi2Set*, or at the latest by
        fmi2ExitInitializationMode (which then returns fmi2Error with a message and leaves state Error)."""
        a = self.api
        c, name = self.new()
        for combo in self.cfg["out_of_range"]:
            label = ", ".join(f"{n} = {x!r}" for n, x in combo)
            self.expect_ok("fmi2SetupExperiment", a.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
            rejected = False
            for i, (n, x) in enumerate(combo):
                last = i == len(combo) - 1
                v = self.fmu.vars[n]
                x = self.resolve(x)
                if not last:
                    self.expect_ok(f"set {n}", self.set_value(c, n, x))
                    continue
                self.emit(e="try", call=f"set {label}", fn=f"fmi2Set{v.type}")
                n0 = len(LOG)
                s = self.set_value(c, n, x)
                msgs = [m for m in LOG[n0:] if m.status >= DISCARD]
                if s != OK:
                    rejected = True
                    ok = s in (ERROR, DISCARD) and bool(msgs)
                    self.emit(e="res", call=f"set {label}", fn=f"fmi2Set{v.type}", status=s, expect="reject", ok=ok,
                              why="" if ok else f"status {s}, messages {msgs}", msg=msgs[0].text[:300] if msgs else "")
                else:
                    self.emit(e="res", call=f"set {label}", fn=f"fmi2Set{v.type}", status=s, expect="any", ok=True,
                              why="accepted: must fail at fmi2ExitInitializationMode", msg="")
            if not rejected:
                self.expect_ok("fmi2EnterInitializationMode", a.fmi2EnterInitializationMode(c))
                self.call(f"fmi2ExitInitializationMode after {label}", "fmi2ExitInitializationMode", c, inst=name,
                          mentions=("fmi2ExitInitializationMode",))
                s = a.fmi2DoStep(c, 0.0, DT, 1)
                self.check(f"no step after a failed initialisation ({label})", s != OK, f"fmi2DoStep returned {s}")
            self.call(f"fmi2Reset after {label}", "fmi2Reset", c, expect="ok", inst=name)
        self.recover(c)

    def case_time_and_steps(self):
        """Wrong communication points, zero/negative/non-finite step sizes, steps past stopTime and invalid
        experiments."""
        a = self.api
        c, name = self.new()
        for label, args in (("startTime = NaN", (0, 0.0, math.nan, 0, 0.0)),
                            ("startTime = +inf", (0, 0.0, math.inf, 0, 0.0)),
                            ("stopTime < startTime", (0, 0.0, 1.0, 1, 0.5)),
                            ("stopTime = NaN", (0, 0.0, 0.0, 1, math.nan)),
                            ("tolerance = -1", (1, -1.0, 0.0, 0, 0.0)),
                            ("tolerance = NaN", (1, math.nan, 0.0, 0, 0.0))):
            self.call(f"fmi2SetupExperiment({label})", "fmi2SetupExperiment", c, *args, inst=name,
                      mentions=("fmi2SetupExperiment",))
        self.drive(c, "StepComplete")  # now at t = DT
        for label, t, h in (("t = 0.5 (not the instance's time)", 0.5, DT), ("t = 0 (back in time)", 0.0, DT),
                            ("t = -DT", -DT, DT), ("t = NaN", math.nan, DT), ("t = +inf", math.inf, DT),
                            ("t = 3 DT (a step skipped)", 3 * DT, DT),
                            ("h = 0", DT, 0.0), ("h = -DT", DT, -DT), ("h = NaN", DT, math.nan),
                            ("h = +inf", DT, math.inf), ("h = -inf", DT, -math.inf)):
            self.call(f"fmi2DoStep({label})", "fmi2DoStep", c, t, h, 1, inst=name, mentions=("fmi2DoStep",))
        self.call("fmi2DoStep at the right time still works", "fmi2DoStep", c, DT, DT, 1, expect="ok", inst=name)
        t = c_double()
        self.call("fmi2GetRealStatus(fmi2LastSuccessfulTime)", "fmi2GetRealStatus", c, LAST_SUCCESSFUL_TIME,
                  byref(t), expect="ok", inst=name)
        self.check("fmi2LastSuccessfulTime = 2 DT", t.value == 2 * DT, f"{t.value}")
        for kind in (DO_STEP_STATUS, PENDING_STATUS, TERMINATED, 99, -1):
            self.call(f"fmi2GetRealStatus(kind={kind})", "fmi2GetRealStatus", c, kind, byref(c_double()), inst=name)
        for kind in (DO_STEP_STATUS, PENDING_STATUS, LAST_SUCCESSFUL_TIME, 99, -1):
            self.call(f"fmi2GetBooleanStatus(kind={kind})", "fmi2GetBooleanStatus", c, kind, byref(c_int()), inst=name)
        # stopTime
        self.expect_ok("fmi2Reset", a.fmi2Reset(c))
        self.expect_ok("fmi2SetupExperiment", a.fmi2SetupExperiment(c, 0, 0.0, 0.0, 1, 2 * DT))
        self.expect_ok("fmi2EnterInitializationMode", a.fmi2EnterInitializationMode(c))
        self.expect_ok("fmi2ExitInitializationMode", a.fmi2ExitInitializationMode(c))
        for k in range(2):
            self.expect_ok("fmi2DoStep", a.fmi2DoStep(c, k * DT, DT, 1))
        self.call("fmi2DoStep past stopTime", "fmi2DoStep", c, 2 * DT, DT, 1, inst=name, mentions=("stopTime",))
        if self.cfg["wrong_step"] is not None:
            # a step that is not a whole number of samples is rejected with a message and changes nothing:
            # the right step from the same point works
            self.expect_ok("fmi2Reset", a.fmi2Reset(c))
            self.drive(c, "StepComplete")
            self.call(f"fmi2DoStep(h = {self.cfg['wrong_step']})", "fmi2DoStep", c, DT, self.cfg["wrong_step"], 1,
                      inst=name, mentions=("whole number",))
            self.expect_ok("fmi2DoStep(right h) after the rejected one", a.fmi2DoStep(c, DT, DT, 1))
        self.recover(c)

    def case_instantiate(self):
        """fmi2Instantiate with bad arguments returns NULL (with a message when it has a logger)."""
        f = self.api.fmi2Instantiate
        guid, res = self.fmu.guid.encode(), self.fmu.resources.encode()
        cb = byref(self.cb.proxied)
        for label, args, logged in (
                ("instanceName = NULL", (None, CO_SIMULATION, guid, res, cb, 0, 0), True),
                ("fmuGUID = NULL", (b"i", CO_SIMULATION, None, res, cb, 0, 0), True),
                ("foreign GUID", (b"i", CO_SIMULATION, b"{00000000-0000-0000-0000-000000000000}", res, cb, 0, 0), True),
                ("GUID of another FMU", (b"i", CO_SIMULATION, (self.other.guid if self.other else "x").encode(), res,
                                         cb, 0, 0), True),
                ("fmuType = fmi2ModelExchange", (b"i", 0, guid, res, cb, 0, 0), True),
                ("fmuType = 7", (b"i", 7, guid, res, cb, 0, 0), True),
                ("fmuType = -1", (b"i", -1, guid, res, cb, 0, 0), True),
                ("functions = NULL, foreign GUID", (b"i", CO_SIMULATION, b"{bad}", res, None, 0, 0), False),
                ("logger = NULL, foreign GUID", (b"i", CO_SIMULATION, b"{bad}", res, byref(self.cb.no_logger), 0, 0),
                 False),
                ("non-UTF-8 name", (b"\xff\xfe", CO_SIMULATION, guid, res, cb, 0, 0), True),
        ):
            self.call(f"fmi2Instantiate({label})", "fmi2Instantiate", *args, expect="null", logged=logged)
        # benign: a resource location that is not a file: URI (a warning), NULL, a raw path; a NULL logger.
        # A rig's FMU builds its variables from the rig file in its resources: without them it cannot
        # exist, so there these are refused (NULL, with the reason logged).
        unusable = (("resourceLocation = http://...", b"http://example.org/r", cb),
                    ("resourceLocation = NULL", None, cb),
                    ("resourceLocation = a plain path", str(self.fmu.dir).encode(), cb))
        if self.kind.startswith("rig_"):
            for label, r, cbs in unusable:
                self.call(f"fmi2Instantiate({label})", "fmi2Instantiate", b"benign", CO_SIMULATION, guid, r, cbs,
                          0, 1, expect="null", logged=True)
            unusable = ()
        for label, r, cbs in (*unusable,
                              ("logger = NULL", res, byref(self.cb.no_logger)),
                              ("functions = NULL", res, None)):
            c = self.call(f"fmi2Instantiate({label})", "fmi2Instantiate", b"benign", CO_SIMULATION, guid, r, cbs, 0,
                          1, expect="ok")
            if c is not None:
                if label.startswith("resourceLocation") or "NULL" in label:
                    # it must still run (the structure falls back on its built-in records)
                    why = self.valid_run(c)
                    self.check(f"an instance with {label} runs", why is None, why or "")
                self.api.fmi2FreeInstance(c)
        self.recover(None)

    def case_fmu_states(self):
        """Foreign, NULL and corrupted FMU states: rejected (or, for random corruption, any status but
        never a crash); a good state still works afterwards."""
        a = self.api
        c, name = self.new()
        self.drive(c, "StepComplete")
        st = c_void_p()
        self.expect_ok("fmi2GetFMUstate", a.fmi2GetFMUstate(c, byref(st)))
        data = self.serialize(c, st)
        zeros = create_string_buffer(512)
        self.call("fmi2SetFMUstate(NULL)", "fmi2SetFMUstate", c, None, inst=name)
        self.call("fmi2SetFMUstate(zeroed buffer)", "fmi2SetFMUstate", c, ctypes.addressof(zeros), inst=name)
        self.call("fmi2SetFMUstate(the instance itself)", "fmi2SetFMUstate", c, c, inst=name)
        fake = c_void_p(ctypes.addressof(zeros))
        self.call("fmi2FreeFMUstate(&zeroed buffer)", "fmi2FreeFMUstate", c, byref(fake), inst=name)
        self.call("fmi2SerializedFMUstateSize(NULL state)", "fmi2SerializedFMUstateSize", c, None,
                  byref(c_size_t()), inst=name)
        self.call("fmi2SerializedFMUstateSize(zeroed buffer)", "fmi2SerializedFMUstateSize", c,
                  ctypes.addressof(zeros), byref(c_size_t()), inst=name)
        small = create_string_buffer(len(data))
        self.call("fmi2SerializeFMUstate(buffer 1 byte short)", "fmi2SerializeFMUstate", c, st, small, len(data) - 1,
                  inst=name)
        self.call("fmi2SerializeFMUstate(size 0)", "fmi2SerializeFMUstate", c, st, small, 0, inst=name)

        def deser(label, blob, expect="reject"):
            b = create_string_buffer(bytes(blob), max(len(blob), 1))
            out = c_void_p()
            s = self.call(f"fmi2DeSerializeFMUstate({label})", "fmi2DeSerializeFMUstate", c, b, len(blob), byref(out),
                          expect=expect, inst=name)
            return s, out

        deser("0 bytes", b"")
        deser("zeros", bytes(len(data)))
        deser("1 byte extra", data + b"\0")
        for cut in sorted({1, 8, 21, 29, len(data) // 3, len(data) // 2, len(data) - 8, len(data) - 1}):
            deser(f"truncated to {cut} bytes", data[:cut])
        off = self.state_code_offset(data)
        for label, pos, value in (("magic", 0, b"X"), ("format version", 21, b"\x07"),
                                  ("model identifier length", 29, b"\xff"), ("model identifier", 37, b"Z"),
                                  ("GUID", off - 5, b"!"), ("state code = 6 (Fatal)", off, b"\x06"),
                                  ("state code = 99", off, b"\x63")):
            blob = bytearray(data)
            blob[pos:pos + len(value)] = value
            deser(f"{label} corrupted", blob)
        if self.other is not None:
            oc = self.other.instantiate(f"other-state-{self.kind}", self.cb.proxied)
            self.other.api.fmi2SetupExperiment(oc, 0, 0.0, 0.0, 0, 0.0)
            self.other.api.fmi2EnterInitializationMode(oc)
            self.other.api.fmi2ExitInitializationMode(oc)
            ost = c_void_p()
            self.other.api.fmi2GetFMUstate(oc, byref(ost))
            size = c_size_t()
            self.other.api.fmi2SerializedFMUstateSize(oc, ost, byref(size))
            ob = create_string_buffer(size.value)
            self.other.api.fmi2SerializeFMUstate(oc, ost, ob, size.value)
            deser(f"a {self.other.identifier} state", ob.raw, expect="reject")
            self.call(f"fmi2SetFMUstate(a {self.other.identifier} FMU state)", "fmi2SetFMUstate", c, ost, inst=name)
            self.call(f"fmi2FreeFMUstate(a {self.other.identifier} FMU state)", "fmi2FreeFMUstate", c, byref(ost),
                      inst=name)
            self.other.api.fmi2FreeFMUstate(oc, byref(ost))
            self.other.api.fmi2FreeInstance(oc)
        # random corruption of the model's part: any status, no crash; an accepted state can be set and stepped
        rng = random.Random(f"{self.kind}-fmu-state")
        accepted = 0
        n_mut = 120
        for i in range(n_mut):
            blob = bytearray(data)
            pos = rng.randrange(off, len(data))
            how = rng.choice(("ff", "00", "rand", "len"))
            if how == "ff":
                blob[pos] = 0xFF
            elif how == "00":
                blob[pos] = 0
            elif how == "rand":
                blob[pos] = rng.randrange(256)
            else:  # 8 bytes of a huge number (lengths, counts, integers)
                blob[pos:pos + 8] = struct.pack("<Q", rng.choice((2 ** 63, 2 ** 40, 2 ** 32 - 1, 10 ** 9)))
                blob = blob[:len(data)]
            s, out = deser(f"random corruption {i} ({how} at {pos})", blob, expect="any")
            if s == OK and out.value:
                accepted += 1
                self.call(f"fmi2SetFMUstate(corrupted {i})", "fmi2SetFMUstate", c, out, expect="any", inst=name)
                self.call(f"fmi2GetReal after corrupted {i}", "fmi2GetReal", *self.valid_args("fmi2GetReal", c),
                          expect="any", inst=name)
                lt = c_double()
                a.fmi2GetRealStatus(c, LAST_SUCCESSFUL_TIME, byref(lt))
                self.call(f"fmi2DoStep after corrupted {i}", "fmi2DoStep", c, lt.value, DT, 1, expect="any", inst=name)
                self.expect_ok("fmi2FreeFMUstate", a.fmi2FreeFMUstate(c, byref(out)))
                self.expect_ok("fmi2SetFMUstate(good)", a.fmi2SetFMUstate(c, st))
        self.check(f"{accepted} of {n_mut} corrupted states were accepted", True)
        # the good state still restores and steps
        self.call("fmi2SetFMUstate(good state)", "fmi2SetFMUstate", c, st, expect="ok", inst=name)
        self.call("fmi2DoStep after restoring", "fmi2DoStep", c, DT, DT, 1, expect="ok", inst=name)
        s, good = deser("the good bytes", data, expect="ok")
        if good.value:
            self.call("fmi2SetFMUstate(deserialized)", "fmi2SetFMUstate", c, good, expect="ok", inst=name)
            self.expect_ok("fmi2FreeFMUstate", a.fmi2FreeFMUstate(c, byref(good)))
        self.expect_ok("fmi2FreeFMUstate", a.fmi2FreeFMUstate(c, byref(st)))
        self.recover(c)

    def case_debug_logging(self):
        """Unknown log categories (one with printf directives), and the raw logger: format "%s", the
        message as the first variadic argument, the environment passed back."""
        a = self.api
        c, name = self.new()
        for cat in ("noSuchCategory", "%s%s%n%n", ""):
            self.call(f"fmi2SetDebugLogging({cat!r})", "fmi2SetDebugLogging", c, 1, 1, strings(cat), inst=name,
                      mentions=("fmi2SetDebugLogging",))
        self.call("fmi2SetDebugLogging(logAll)", "fmi2SetDebugLogging", c, 1, 1, strings("logAll"), expect="ok",
                  inst=name)
        a.fmi2FreeInstance(c)
        # the raw logger
        n0 = len(LOG)
        c, name = self.new("raw", callbacks=self.cb.raw)
        self.call("fmi2DoStep in Instantiated (raw logger)", "fmi2DoStep", c, 0.0, DT, 1, inst=name)
        self.call("fmi2SetDebugLogging('%n%n%n%s', raw logger)", "fmi2SetDebugLogging", c, 1, 1, strings("%n%n%n%s"),
                  inst=name)
        msgs = LOG[n0:]
        self.check("the logger is called with the format '%s'", msgs and all(m.format == "%s" for m in msgs),
                   repr([(m.format, m.text) for m in msgs[:3]]))
        self.check("the message arrives as the first variadic argument", any("%n%n%n%s" in m.text for m in msgs),
                   repr([m.text for m in msgs[:3]]))
        a.fmi2FreeInstance(c)
        # a NULL logger: errors must not crash
        c = self.fmu.instantiate(f"{self.kind}-nolog", self.cb.no_logger)
        self.call("fmi2DoStep in Instantiated (NULL logger)", "fmi2DoStep", c, 0.0, DT, 1, expect="silent")
        self.call("fmi2GetReal(9999) (NULL logger)", "fmi2GetReal", c, uints(9999), 1, doubles(0.0), expect="silent")
        self.recover(c)

    def case_other_functions(self):
        """The constant functions, and calls after fmi2Terminate / in Terminated that the table allows."""
        a = self.api
        plat = a.fmi2GetTypesPlatform()
        ver = a.fmi2GetVersion()
        self.check("fmi2GetTypesPlatform is 'default'", plat == b"default", repr(plat))
        self.check("fmi2GetVersion is '2.0'", ver == b"2.0", repr(ver))
        c, name = self.new()
        self.drive(c, "Terminated")
        self.call("fmi2Terminate twice", "fmi2Terminate", c, inst=name, mentions=("Terminated",))
        self.call("fmi2GetReal in Terminated", "fmi2GetReal", *self.valid_args("fmi2GetReal", c), expect="ok", inst=name)
        self.recover(c)

    def case_extreme(self, name):
        """A huge, a tiny and a huge negative finite value for one Real parameter: rejected by fmi2Set* or
        fmi2ExitInitializationMode, or accepted and then the outputs after a step are finite (or the step
        fails) - never a hang, a crash or silent NaN outputs."""
        a = self.api
        c, inst = self.new()
        for x in EXTREME_VALUES:
            statuses = []
            self.expect_ok("fmi2SetupExperiment", a.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0))
            s = self.call(f"fmi2SetReal({name} = {x!r})", "fmi2SetReal", c, uints(self.fmu.vr(name)), 1, doubles(x),
                          expect="any", inst=inst)
            statuses.append(s)
            if s == OK:
                self.expect_ok("fmi2EnterInitializationMode", a.fmi2EnterInitializationMode(c))
                s = self.call(f"fmi2ExitInitializationMode after {name} = {x!r}", "fmi2ExitInitializationMode", c,
                              expect="any", inst=inst)
                statuses.append(s)
                if s == OK:
                    self.set_inputs(c)
                    h = x if name in ("sample_time", "integration_step") else DT
                    s = self.call(f"fmi2DoStep(h = {h!r}) after {name} = {x!r}", "fmi2DoStep", c, 0.0, h, 1,
                                  expect="any", inst=inst)
                    statuses.append(s)
                    if s == OK:
                        s, y = self.get_reals(c, self.cfg["outputs"])
                        self.check(f"{name} = {x!r} accepted: finite outputs after a step",
                                   s != OK or all(math.isfinite(v) for v in y),
                                   f"fmi2GetReal returned {s}, outputs {dict(zip(self.cfg['outputs'], y))}")
            if FATAL in statuses:  # only fmi2FreeInstance is left
                a.fmi2FreeInstance(c)
                c, inst = self.new()
            else:
                self.expect_ok("fmi2Reset", a.fmi2Reset(c))
        self.recover(c)

    STATIC_CASES = ("wrong_state", "null_component", "null_arrays", "unknown_vr", "nonfinite", "out_of_range",
                    "time_and_steps", "instantiate", "fmu_states", "debug_logging", "other_functions")

    def cases(self, extreme="sample"):
        """(name, function) of every case, the per-parameter extreme-value cases last: all Real
        parameters (``extreme="all"``), or the representative ``EXTREME_SAMPLE`` (the default, for CI)."""
        out = [(c, getattr(self, f"case_{c}")) for c in self.STATIC_CASES]
        for n in self.fmu.names("parameter", "Real"):
            if extreme == "all" or n in EXTREME_SAMPLE.get(self.kind, ()):
                out.append((f"extreme:{n}", lambda n=n: self.case_extreme(n)))
        return out

    def run(self, skip=(), extreme="sample"):
        for case, fn in self.cases(extreme):
            if case in skip:
                continue
            self.case = case
            self.emit(e="case")
            try:
                fn()
            except Exception as e:  # a harness failure, not an FMU crash: record and go on
                self.emit(e="check", what="case ran to the end", ok=False, why=f"{type(e).__name__}: {e}")
            self.emit(e="end")


EXTREME_VALUES = (1e308, -1e308, 5e-324)
# The Real parameters whose extreme values CI tries (MARTHS_CONFORMANCE_EXTREME=all: every Real parameter).
EXTREME_SAMPLE = {
    "controller": ("w1_1_b1", "w2_1_c1", "gamma_factor", "pe_delay_1", "sample_time", "lqg_r_input", "plant_h1_zero_1"),
    "plant": ("noise_std", "noise_sample_time", "force_sample_time", "unc_frame", "plant_h11_gain", "plant_h12_gain"),
    "structure": ("ground_motion_scale", "integration_step"),
}


# --------------------------------------------------------------------------- the parent: one child per FMU
def read_events(path: Path) -> list[dict]:
    events = []
    if path.exists():
        for line in path.read_text().splitlines():
            try:
                events.append(json.loads(line))
            except json.JSONDecodeError:  # a line cut by a crash
                pass
    return events


def run_suite(kind: str, fmu: Path, other: Path | None, out: Path, hang_s: float = 2.0, startup_s: float = 60.0,
              max_restarts: int = 60, extreme: str = "sample", log=None) -> dict:
    """Runs the cases for one FMU in child processes (this file as a script). A child that dies of a
    signal, or prints nothing for ``hang_s`` seconds once it has started (``startup_s`` before its first
    line), is counted as a crash or a hang of the call in progress; the next child skips the cases
    already done and that one. Returns the summary."""
    import signal
    import subprocess
    import time
    out = Path(out)
    out.unlink(missing_ok=True)
    stderr_path = out.with_suffix(".stderr")
    stderr_path.unlink(missing_ok=True)
    skip: set[str] = set()
    incidents = []
    for _ in range(max_restarts):
        cmd = [sys.executable, str(Path(__file__).resolve()), "--kind", kind, "--fmu", str(fmu), "--out", str(out),
               "--skip", ",".join(sorted(skip)), "--extreme", extreme]
        if other is not None:
            cmd += ["--other-fmu", str(other)]
        with open(stderr_path, "ab") as err:
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
            start_size = out.stat().st_size if out.exists() else 0
            last_size, last_change, hung = start_size, time.monotonic(), False
            while proc.poll() is None:
                time.sleep(0.05)
                size = out.stat().st_size if out.exists() else 0
                if size != last_size:
                    last_size, last_change = size, time.monotonic()
                elif time.monotonic() - last_change > (hang_s if size > start_size else startup_s):
                    proc.kill()
                    proc.wait()
                    hung = True
        rc = proc.returncode
        events = read_events(out)
        done = {e["case"] for e in events if e["e"] == "end"}
        if rc == 0 and not hung:
            break
        started = [e["case"] for e in events if e["e"] == "case"]
        current = next((c for c in reversed(started) if c not in done), None)
        tries = [e for e in events if e["e"] in ("try", "res") and e.get("case") == current]
        last_try = tries[-1] if tries and tries[-1]["e"] == "try" else None
        kind_of = "hang" if hung else ("crash" if rc < 0 else f"exit {rc}")
        sig = ""
        if rc is not None and rc < 0:
            try:
                sig = signal.Signals(-rc).name
            except ValueError:
                sig = str(-rc)
        incidents.append(dict(kind=kind_of, case=current, call=last_try["call"] if last_try else None,
                              signal=sig, after_s=hang_s if hung else None))
        if log:
            log(f"{kind}: {kind_of} {sig} in case {current}, call {incidents[-1]['call']}")
        if current is None:
            break
        skip |= done | {current}
    return summarize(kind, read_events(out), incidents, stderr_path)


def summarize(kind, events, incidents, stderr_path=None) -> dict:
    res = [e for e in events if e["e"] == "res"]
    tries = [e for e in events if e["e"] == "try"]
    errors = [e for e in res if e["status"] in (ERROR, DISCARD) or (e["fn"] == "fmi2Instantiate" and e["status"] is None)]
    failures = [dict(case=e["case"], call=e["call"], why=e["why"]) for e in res if not e["ok"]]
    failures += [dict(case=e["case"], call=e["what"], why=e["why"]) for e in events if e["e"] == "check" and not e["ok"]]
    recoveries = [e for e in events if e["e"] == "recovery"]
    failures += [dict(case=e["case"], call="recovery (fmi2Reset / fresh instance, then a valid run)", why=e["why"])
                 for e in recoveries if e["reset"] is False or not e["fresh"]]
    must_reject = [e for e in res if e["expect"] in ("reject", "silent", "null")]
    return dict(
        fmu=kind,
        calls_tried=len(tries),
        errors_returned=len(errors),
        invalid_calls=len(must_reject),
        invalid_calls_rejected=sum(1 for e in must_reject if e["ok"]),
        benign_calls=sum(1 for e in res if e["expect"] == "ok"),
        benign_calls_ok=sum(1 for e in res if e["expect"] == "ok" and e["ok"]),
        other_calls=sum(1 for e in res if e["expect"] == "any"),
        checks=sum(1 for e in events if e["e"] == "check"),
        recoveries=len(recoveries),
        recoveries_ok=sum(1 for e in recoveries if e["reset"] is not False and e["fresh"]),
        crashes=sum(1 for i in incidents if i["kind"] != "hang"),
        hangs=sum(1 for i in incidents if i["kind"] == "hang"),
        incidents=incidents,
        failures=failures,
        cases=sorted({e["case"] for e in events if e["e"] == "end"}),
        functions_called=sorted({e["fn"] for e in res}),
        wrong_state_calls_rejected=sorted(e["call"] for e in res
                                          if e["case"] == "wrong_state" and e["expect"] == "reject" and e["ok"]),
        stderr_tail=(stderr_path.read_text(errors="replace")[-2000:] if stderr_path and stderr_path.exists() else ""),
    )


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kind", required=True, choices=("controller", "plant", "structure", "rig_controller", "rig_plant"))
    p.add_argument("--fmu", required=True, type=Path)
    p.add_argument("--other-fmu", type=Path)
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--skip", default="")
    p.add_argument("--extreme", choices=("sample", "all"), default="sample")
    p.add_argument("--summary", action="store_true", help="run as the parent (child processes, crash and hang "
                                                           "detection) and print the summary")
    args = p.parse_args(argv)
    if args.summary:
        print(json.dumps(run_suite(args.kind, args.fmu, args.other_fmu, args.out, extreme=args.extreme, log=print),
                         indent=1))
        return 0
    with tempfile.TemporaryDirectory(prefix="marths-conformance-") as work:
        fmu = Fmu(args.fmu, Path(work))
        other = Fmu(args.other_fmu, Path(work)) if args.other_fmu else None
        with open(args.out, "a") as out:
            Harness(args.kind, fmu, other, out, Path(work)).run(skip=set(filter(None, args.skip.split(","))),
                                                                extreme=args.extreme)
    return 0


if __name__ == "__main__":
    sys.exit(main())
