"""The C99 (:func:`render_c`) and dependency-free Python (:func:`render_python`) text of a
:class:`~.controller_code.ControllerCode`: fixed-size arrays, a state struct, an init at the trim and a step
function on absolute signals, with the header documenting units, trims, limits, the realization and, for a
scheduled controller, the scheduling law (docs/exports.md).
"""

from __future__ import annotations

import math

import numpy as np

from ...errors import InputError
from ..signals import unit
from .controller_code import ControllerCode

__all__ = ["render_c", "render_python"]


# ---------------------------------------------------------------------------------------------------------------
# C99
# ---------------------------------------------------------------------------------------------------------------

def _c_num(x: float) -> str:
    if math.isinf(x):
        return "HR_INF" if x > 0 else "-HR_INF"
    return repr(float(x))


def _c_array(name: str, M: np.ndarray, rows: int, cols: int | None = None, ctype: str = "hr_real") -> str:
    """A static const array (at least one element: C has no zero-size arrays)."""
    num = _c_num if ctype == "hr_real" else (lambda v: str(int(v)))
    if cols is None:
        vals = [num(v) for v in np.asarray(M).ravel()] or ["0"]
        return f"static const {ctype} {name}[{max(rows, 1)}] = {{{', '.join(vals)}}};\n"
    body = []
    for i in range(max(rows, 1)):
        row = [num(M[i, j]) for j in range(cols)] if i < rows else []
        body.append("    {" + ", ".join(row or ["0"]) + "}")
    return f"static const {ctype} {name}[{max(rows, 1)}][{max(cols, 1)}] = {{\n" + ",\n".join(body) + "\n};\n"


def _signal_doc(names, values=None, what="") -> str:
    lines = []
    for i, n in enumerate(names):
        extra = f", {what} {values[i]:.17g}" if values is not None else ""
        lines.append(f" *   [{i}] {n} ({unit(n) or 'unit as designed'}{extra})")
    return "\n".join(lines) if lines else " *   (none)"


def _blocks_doc(code: ControllerCode) -> str:
    return "\n".join(f" *   {b.name}: {b.states[1] - b.states[0]} states ({b.form}, cond(T) = {b.condition:.3g}), "
                     f"drives {', '.join(code.commands[code.outputs[o][1]] for o in range(*b.outputs))}"
                     for b in code.blocks)


def _schedule_doc(code: ControllerCode) -> str:
    sc = code.schedule
    if sc is None:
        return ""
    vals = ", ".join(f"{v:.6g}" for v in sc.values)
    law = ("cmd = sat(u_trim(s) + U), U += sum_o w_p(o)(s) (y_o[k] - y_o[k-1]) (the velocity form\n"
           " *   of Kaminer, Pascoal, Khargonekar & Coleman, Automatica 31(8), 1995: while the weights move only the\n"
           " *   increments are blended, so no point brings a step with it)" if sc.blending == "increments" else
           "cmd = sat(u_trim(s) + sum_o w_p(o)(s) y_o) (output blending)")
    return f"""
 *
 * SCHEDULED: {sc.npts} design points of the scheduling variable sched = {sc.variable} ({unit(sc.variable)}, absolute,
 * as measured) at {vals}. Every point's controllers run at every sample. Each sample:
 *   s = sched on the first sample, then s += {sc.alpha!r} (sched - s) (low-pass, tau = {sc.filter_tau_s:g} s);
 *   weights w_i(s): piecewise linear between the two points around s, all on the end point outside (and on
 *   the first point while s is not finite); the trims of the measured channels and of the commands are
 *   interpolated with the same weights (MEAS_TRIMS, CMD_TRIMS: one row per point);
 *   the controller inputs of a measurement are meas - trim(s); a tracking error is ref - meas;
 *   {law}.
 * The block of each output o and its point p(o) are OUT_CMD and OUT_POINT."""


def _hold_doc(code: ControllerCode) -> str:
    hd = code.hold
    if hd is None:
        return ""
    axes = "; ".join(f"{a} from {v}, gain {g:.6g} rad per m/s"
                     for a, v, g in zip(hd.attitudes, hd.velocities, hd.gains))
    return f"""
 *
 * VELOCITY HOLD (attitude command, velocity hold; docs/designs.md, hover-attitude): {axes}.
 * Each sample, before the controller, per axis i: b = HOLD_GAIN[i] (meas[HOLD_VEL[i]] - HOLD_VEL_TRIM[i]);
 *   l[i] += HOLD_BETA (b - l[i]) (washout); while the stick is deflected, |ref[HOLD_REF[i]] - HOLD_ATT_TRIM[i]| >
 *   HOLD_THRESHOLD ({hd.threshold_rad:g} rad), f[i] = ref - HOLD_ATT_TRIM[i] and the reference is the stick's;
 *   while it is centred f[i] += HOLD_ALPHA ((b - l[i]) - f[i]) and the controller's reference is
 *   HOLD_ATT_TRIM[i] + f[i] (a braking attitude from the measured velocity)."""


def _header_comment(code: ControllerCode, lang_note: str) -> str:
    R = code.realization
    lims = ", ".join(f"{c} [{_c_num(lo)}, {_c_num(hi)}] rad" for c, lo, hi in
                     zip(code.commands, code.command_min, code.command_max))
    what = "scheduled controller" if code.schedule is not None else "discrete controller"
    at = " of the first point" if code.schedule is not None else ""
    return f"""helirobust {code.version}: {what} of design '{code.design}'
 * (export content sha256 {code.content_sha256}).
 * {lang_note}
 *
 * Sample time {code.dt:.17g} s ({1 / code.dt:g} Hz); {code.nx} states, {R.form} realization,
 * cond(T) = {R.condition:.3g} (the largest of its blocks'). Blocks of the stacked controller:
{_blocks_doc(code)}
 * All signals are SI (m/s, rad/s, rad, m). Call step once per sample, with the measurements of that sample.
 *
 * meas: the measured channels, ABSOLUTE values as the sensors give them (trim{at}):
{_signal_doc(code.measured, code.measured_trim, "trim")}
 * ref: the references, ABSOLUTE values (hold a channel with its trim value):
{_signal_doc(code.references)}
 * cmd: the actuator commands, ABSOLUTE, clipped to the limits (trim{at}):
{_signal_doc(code.commands, code.command_trim, "trim")}
 * limits: {lims or 'none'}
 *
 * Convention (docs/exports.md): positive feedback u = K v on deviations from the trim; v[i] is the tracking
 * error ref - meas of a channel with a reference or the measurement minus its trim;
 * cmd = sat(trim + u).{_schedule_doc(code)}{_hold_doc(code)}
 * State update x+ = x + ((A - I) x + B v). Anti-windup (conditional integration): while a command is
 * clipped, the {int(code.slow.sum())} states of the modes slower than the slow-mode bound (SLOW[i] = 1) are held.
 * With anti_windup = 0 (the default) the state ignores the clipping: the plain controller, as the
 * helirobust nonlinear flight runs it (docs/exports.md has the measured recovery of both)."""


_C_SCHEDULE_STEP = """
    /* the scheduling variable, low-pass filtered; the weights of the points; the trims at s */
    if (!s->started) {
        s->sched = sched;
        s->started = 1;
    } else {
        s->sched += SCHED_ALPHA * (sched - s->sched);
    }
    for (i = 0; i < HR_NPOINTS; ++i) w[i] = 0;
    if (s->sched - s->sched != 0 || s->sched <= SCHED_VALUES[0]) {  /* not finite, or below the first point */
        w[0] = 1;
    } else if (s->sched >= SCHED_VALUES[HR_NPOINTS - 1]) {
        w[HR_NPOINTS - 1] = 1;
    } else {
        i = 0;
        while (SCHED_VALUES[i + 1] < s->sched) ++i;
        acc = (s->sched - SCHED_VALUES[i]) / (SCHED_VALUES[i + 1] - SCHED_VALUES[i]);
        w[i] = 1 - acc;
        w[i + 1] = acc;
    }
    for (j = 0; j < HR_NMEAS; ++j) {
        acc = 0;
        for (i = 0; i < HR_NPOINTS; ++i) acc += w[i] * MEAS_TRIMS[i][j];
        mtrim[j] = acc;
    }
    for (j = 0; j < HR_NU; ++j) {
        acc = 0;
        for (i = 0; i < HR_NPOINTS; ++i) acc += w[i] * CMD_TRIMS[i][j];
        u[j] = acc;
    }
"""


_C_HOLD_STEP = """
    /* the velocity hold: the attitude references the controller sees */
    for (i = 0; i < HR_NREF; ++i) rr[i] = ref[i];
    for (i = 0; i < HR_NHOLD; ++i) {
        acc = HOLD_GAIN[i] * (meas[HOLD_VEL[i]] - HOLD_VEL_TRIM[i]);
        s->hold_l[i] += HOLD_BETA * (acc - s->hold_l[i]);
        dev = ref[HOLD_REF[i]] - HOLD_ATT_TRIM[i];
        if (dev > HOLD_THRESHOLD || dev < -HOLD_THRESHOLD) {
            s->hold_f[i] = dev;
        } else {
            s->hold_f[i] += HOLD_ALPHA * ((acc - s->hold_l[i]) - s->hold_f[i]);
            rr[HOLD_REF[i]] = HOLD_ATT_TRIM[i] + s->hold_f[i];
        }
    }
"""


def render_c(code: ControllerCode, *, precision: str = "double", prefix: str = "helirobust_controller"
             ) -> dict[str, str]:
    """The C99 header and source: ``{"<prefix>.h": ..., "<prefix>.c": ...}``.

    Fixed-size arrays, no dynamic memory, no library beyond ``<math.h>``-free arithmetic. ``hr_real`` is
    ``double`` or ``float`` (``precision``; ``-DHR_REAL=float`` at compile time overrides it). A scheduled
    controller's ``hr_step`` takes the measured scheduling variable ``sched`` as well.
    """
    if precision not in ("double", "float"):
        raise InputError("--precision", f"must be 'double' or 'float', got {precision!r}")
    R, sc = code.realization, code.schedule
    nx, nv, nu, ny = code.nx, len(code.inputs), len(code.commands), len(code.outputs)
    nm, nr = len(code.measured), len(code.references)
    guard = prefix.upper().replace("-", "_") + "_H"
    sched_arg = ", hr_real sched" if sc is not None else ""
    sched_h = "" if sc is None else f"""#define HR_NPOINTS {sc.npts}      /* design points of the schedule */
#define HR_SCHED_VARIABLE "{sc.variable}"
"""
    sched_fields = "" if sc is None else """\
    hr_real y_prev[HR_NY];               /* the outputs of the last sample (increments blending) */
    hr_real u_sum[HR_NU];                /* the held sum of the blended increments */
    hr_real sched;                       /* the filtered scheduling variable */
    int started;                         /* 0 until the first sample */
"""
    hd = code.hold
    hold_h = "" if hd is None else f"#define HR_NHOLD {hd.naxes}        /* axes of the velocity hold */\n"
    hold_fields = "" if hd is None else """\
    hr_real hold_f[HR_NHOLD];            /* the velocity hold's attitude reference (deviation from trim) */
    hr_real hold_l[HR_NHOLD];            /* the velocity hold's washout state */
"""
    step_doc = ("meas[HR_NMEAS], ref[HR_NREF] and the measured scheduling variable sched (absolute, "
                f"{unit(sc.variable)}) in, cmd[HR_NU] out" if sc is not None else
                "meas[HR_NMEAS] and ref[HR_NREF] in, cmd[HR_NU] out")
    h = f"""/* {_header_comment(code, "C99, fixed-size arrays, no dynamic memory.")}
 */
#ifndef {guard}
#define {guard}

#ifndef HR_REAL
#define HR_REAL {precision}
#endif
typedef HR_REAL hr_real;

#define HR_NX {nx}          /* controller states */
#define HR_NV {nv}          /* controller inputs v */
#define HR_NY {ny}          /* controller outputs (blocks' outputs, summed into the commands) */
#define HR_NMEAS {nm}       /* measured channels (meas) */
#define HR_NREF {nr}        /* references (ref) */
#define HR_NU {nu}          /* actuator commands (cmd) */
#define HR_SAMPLE_TIME_S {code.dt!r}
{sched_h}{hold_h}
typedef struct {{
    hr_real x[HR_NX > 0 ? HR_NX : 1];   /* controller state (zero at the trim) */
{sched_fields}{hold_fields}\
    int anti_windup;                     /* 1: hold the slow states while a command is clipped; 0 (default):
                                            the plain controller, as the helirobust nonlinear flight runs it */
}} hr_state;

/* The state at the trim, anti-windup off. */
void hr_init(hr_state *s);

/* One sample: {step_doc} (absolute, SI; see above). */
void hr_step(hr_state *s, const hr_real meas[], const hr_real ref[]{sched_arg}, hr_real cmd[]);

#endif
"""
    trim_m = "mtrim" if sc is not None else "MEAS_TRIM"
    rname = "ref" if hd is None else "rr"
    vlines = []
    for i, (name, m, r) in enumerate(code.inputs):
        vlines.append(f"    v[{i}] = {rname}[{r}] - meas[{m}];  /* {name} */" if r >= 0 else
                      f"    v[{i}] = meas[{m}] - {trim_m}[{m}];  /* {name} */")
    if sc is None:
        tables = (f"{_c_array('MEAS_TRIM', code.measured_trim, nm)}{_c_array('CMD_TRIM', code.command_trim, nu)}")
        decl = ""
        trims = "    for (i = 0; i < HR_NU; ++i) u[i] = CMD_TRIM[i];\n"
        blend = "        u[OUT_CMD[i]] += acc;\n"
        init = ""
    else:
        tables = (f"{_c_array('SCHED_VALUES', sc.values, sc.npts)}"
                  f"static const hr_real SCHED_ALPHA = {sc.alpha!r};\n"
                  f"{_c_array('MEAS_TRIMS', sc.measured_trims, sc.npts, nm)}"
                  f"{_c_array('CMD_TRIMS', sc.command_trims, sc.npts, nu)}"
                  f"{_c_array('OUT_POINT', np.array([p for _, _, p in code.outputs]), ny, ctype='int')}")
        decl = "    hr_real w[HR_NPOINTS];\n    hr_real mtrim[HR_NMEAS > 0 ? HR_NMEAS : 1];\n"
        trims = _C_SCHEDULE_STEP
        if sc.blending == "increments":
            blend = ("        s->u_sum[OUT_CMD[i]] += w[OUT_POINT[i]] * (acc - s->y_prev[i]);\n"
                     "        s->y_prev[i] = acc;\n")
            trims_after = "    for (i = 0; i < HR_NU; ++i) u[i] += s->u_sum[i];\n"
        else:
            blend = "        u[OUT_CMD[i]] += w[OUT_POINT[i]] * acc;\n"
            trims_after = ""
        init = ("    for (i = 0; i < HR_NY; ++i) s->y_prev[i] = 0;\n    for (i = 0; i < HR_NU; ++i) s->u_sum[i] = 0;\n"
                "    s->sched = 0;\n    s->started = 0;\n")
        blend_after = trims_after
    if sc is None:
        blend_after = ""
    if hd is not None:
        ints = {"ctype": "int"}
        tables += (f"{_c_array('HOLD_REF', np.array(hd.ref_index), hd.naxes, **ints)}"
                   f"{_c_array('HOLD_VEL', np.array(hd.vel_index), hd.naxes, **ints)}"
                   f"{_c_array('HOLD_GAIN', hd.gains, hd.naxes)}{_c_array('HOLD_ATT_TRIM', hd.attitude_trim, hd.naxes)}"
                   f"{_c_array('HOLD_VEL_TRIM', hd.velocity_trim, hd.naxes)}"
                   f"static const hr_real HOLD_THRESHOLD = {hd.threshold_rad!r};\n"
                   f"static const hr_real HOLD_ALPHA = {hd.alpha!r};\nstatic const hr_real HOLD_BETA = {hd.beta!r};\n")
        decl += "    hr_real rr[HR_NREF > 0 ? HR_NREF : 1];\n    hr_real dev;\n"
        trims += _C_HOLD_STEP
        init += "    for (i = 0; i < HR_NHOLD; ++i) {\n        s->hold_f[i] = 0;\n        s->hold_l[i] = 0;\n    }\n"
    c = f"""/* {_header_comment(code, "C99 source; see the header.")}
 */
#include "{prefix}.h"

#define HR_INF ((hr_real)1e300 * (hr_real)1e300)

{_c_array("A_MINUS_I", R.A - np.eye(nx), nx, nx)}{_c_array("B", R.B, nx, nv)}\
{_c_array("C", R.C, ny, nx)}{_c_array("D", R.D, ny, nv)}\
{tables}\
{_c_array("OUT_CMD", np.array([c for _, c, _ in code.outputs]), ny, ctype="int")}\
{_c_array("CMD_MIN", code.command_min, nu)}{_c_array("CMD_MAX", code.command_max, nu)}\
static const unsigned char SLOW[HR_NX > 0 ? HR_NX : 1] = {{{", ".join(str(int(b)) for b in code.slow) or "0"}}};

void hr_init(hr_state *s)
{{
    int i;
    for (i = 0; i < HR_NX; ++i) {{
        s->x[i] = 0;
    }}
{init}    s->anti_windup = 0;
}}

void hr_step(hr_state *s, const hr_real meas[], const hr_real ref[]{sched_arg}, hr_real cmd[])
{{
    hr_real v[HR_NV > 0 ? HR_NV : 1];
    hr_real u[HR_NU > 0 ? HR_NU : 1];
{decl}    int clipped = 0;
    hr_real xn[HR_NX > 0 ? HR_NX : 1];
    hr_real acc;
    int i, j;
    (void)ref;
{trims}{chr(10).join(vlines)}
    for (i = 0; i < HR_NY; ++i) {{
        acc = 0;
        for (j = 0; j < HR_NX; ++j) acc += C[i][j] * s->x[j];
        for (j = 0; j < HR_NV; ++j) acc += D[i][j] * v[j];
{blend}    }}
{blend_after}    for (i = 0; i < HR_NU; ++i) {{
        cmd[i] = u[i] < CMD_MIN[i] ? CMD_MIN[i] : (u[i] > CMD_MAX[i] ? CMD_MAX[i] : u[i]);
        clipped |= cmd[i] != u[i];
    }}
    for (i = 0; i < HR_NX; ++i) {{
        acc = 0;
        for (j = 0; j < HR_NX; ++j) acc += A_MINUS_I[i][j] * s->x[j];
        for (j = 0; j < HR_NV; ++j) acc += B[i][j] * v[j];
        xn[i] = (s->anti_windup && clipped && SLOW[i]) ? s->x[i] : s->x[i] + acc;
    }}
    for (i = 0; i < HR_NX; ++i) s->x[i] = xn[i];
}}
"""
    return {f"{prefix}.h": h, f"{prefix}.c": c}


# ---------------------------------------------------------------------------------------------------------------
# Python
# ---------------------------------------------------------------------------------------------------------------

def _py_list(M: np.ndarray) -> str:
    M = np.asarray(M, dtype=float)
    if M.ndim == 1:
        return "[" + ", ".join(repr(float(x)) for x in M) + "]"
    return "[\n" + "".join("    [" + ", ".join(repr(float(x)) for x in row) + "],\n" for row in M) + "]"


_PY_SCHEDULE = '''
    def _schedule(self, sched):
        """The filtered scheduling variable, the weights of the points and the trims there."""
        self.s = sched if not self.started else self.s + SCHED_ALPHA * (sched - self.s)
        self.started = True
        s, n = self.s, len(SCHED_VALUES)
        w = [0.0] * n
        if s - s != 0 or s <= SCHED_VALUES[0]:
            w[0] = 1.0
        elif s >= SCHED_VALUES[-1]:
            w[-1] = 1.0
        else:
            i = 0
            while SCHED_VALUES[i + 1] < s:
                i += 1
            a = (s - SCHED_VALUES[i]) / (SCHED_VALUES[i + 1] - SCHED_VALUES[i])
            w[i], w[i + 1] = 1.0 - a, a
        mtrim = [sum(w[i] * MEAS_TRIMS[i][j] for i in range(n)) for j in range(len(MEASURED))]
        utrim = [sum(w[i] * CMD_TRIMS[i][j] for i in range(n)) for j in range(len(COMMANDS))]
        return w, mtrim, utrim
'''


_PY_HOLD = '''
    def _hold(self, meas, ref):
        """The velocity hold: the attitude references the controller sees (see the module docstring)."""
        rr = list(ref)
        for i, (r, m) in enumerate(zip(HOLD_REF, HOLD_VEL)):
            b = HOLD_GAIN[i] * (meas[m] - HOLD_VEL_TRIM[i])
            self.hold_l[i] += HOLD_BETA * (b - self.hold_l[i])
            dev = ref[r] - HOLD_ATT_TRIM[i]
            if abs(dev) > HOLD_THRESHOLD:
                self.hold_f[i] = dev
            else:
                self.hold_f[i] += HOLD_ALPHA * ((b - self.hold_l[i]) - self.hold_f[i])
                rr[r] = HOLD_ATT_TRIM[i] + self.hold_f[i]
        return rr
'''


def render_python(code: ControllerCode) -> str:
    """A dependency-free Python module (standard library only) with the same step function as the C code."""
    R, sc = code.realization, code.schedule
    doc = _header_comment(code, "Python, standard library only.").replace(" * ", "").replace(" *", "")
    inputs = ", ".join(f"({n!r}, {m}, {r})" for n, m, r in code.inputs)
    outputs = ", ".join(f"({n!r}, {c}, {p})" for n, c, p in code.outputs)
    if sc is None:
        use = "cmd = c.step(meas, ref)    # lists of floats, in the orders MEASURED, REFERENCES and COMMANDS"
        tables = f"MEAS_TRIM = {_py_list(code.measured_trim)}\nCMD_TRIM = {_py_list(code.command_trim)}\n"
        sig, trims, extra = "meas, ref", "        w, mtrim, u = [1.0], MEAS_TRIM, list(CMD_TRIM)\n", ""
        blend = "            u[c] += acc\n"
        after = ""
        reset = ""
    else:
        use = ("cmd = c.step(meas, ref, sched)    # lists of floats (MEASURED, REFERENCES), sched the measured "
               f"{sc.variable}")
        tables = (f"SCHEDULING_VARIABLE = {sc.variable!r}\nSCHED_VALUES = {_py_list(sc.values)}\n"
                  f"SCHED_ALPHA = {sc.alpha!r}\nBLENDING = {sc.blending!r}\n"
                  f"MEAS_TRIMS = {_py_list(sc.measured_trims)}\nCMD_TRIMS = {_py_list(sc.command_trims)}\n"
                  f"MEAS_TRIM, CMD_TRIM = MEAS_TRIMS[0], CMD_TRIMS[0]\n")
        sig, trims, extra = "meas, ref, sched", "        w, mtrim, u = self._schedule(sched)\n", _PY_SCHEDULE
        if sc.blending == "increments":
            blend = ("            self.u_sum[c] += w[p] * (acc - self.y_prev[o])\n"
                     "            self.y_prev[o] = acc\n")
            after = "        u = [u[i] + self.u_sum[i] for i in range(len(u))]\n"
        else:
            blend, after = "            u[c] += w[p] * acc\n", ""
        reset = ("        self.y_prev = [0.0] * len(OUTPUTS)\n        self.u_sum = [0.0] * len(COMMANDS)\n"
                 "        self.s, self.started = 0.0, False\n")
    hd = code.hold
    hold_py = ""
    if hd is not None:
        tables += (f"HOLD_REF = {list(hd.ref_index)!r}\nHOLD_VEL = {list(hd.vel_index)!r}\n"
                   f"HOLD_GAIN = {_py_list(hd.gains)}\nHOLD_ATT_TRIM = {_py_list(hd.attitude_trim)}\n"
                   f"HOLD_VEL_TRIM = {_py_list(hd.velocity_trim)}\nHOLD_THRESHOLD = {hd.threshold_rad!r}\n"
                   f"HOLD_ALPHA = {hd.alpha!r}\nHOLD_BETA = {hd.beta!r}\n")
        reset += "        self.hold_f = [0.0] * len(HOLD_REF)\n        self.hold_l = [0.0] * len(HOLD_REF)\n"
        extra += _PY_HOLD
        hold_py = "        ref = self._hold(meas, ref)\n"
    return f'''"""{doc}

Use::

    c = Controller()
    {use}
"""

INF = float("inf")
SAMPLE_TIME_S = {code.dt!r}
MEASURED = {list(code.measured)!r}
REFERENCES = {list(code.references)!r}
COMMANDS = {list(code.commands)!r}
#: Per controller input: name, index into meas, index into ref (-1: a measurement).
INPUTS = [{inputs}]
#: Per controller output: name, index into cmd, design point.
OUTPUTS = [{outputs}]
CONTENT_SHA256 = {code.content_sha256!r}

A_MINUS_I = {_py_list(R.A - np.eye(code.nx)) if code.nx else "[]"}
B = {_py_list(R.B) if code.nx else "[]"}
C = {_py_list(R.C)}
D = {_py_list(R.D)}
SLOW = {[bool(b) for b in code.slow]!r}
{tables}CMD_MIN = {_py_list(code.command_min).replace("inf", "INF")}
CMD_MAX = {_py_list(code.command_max).replace("inf", "INF")}


class Controller:
    """The controller state at the trim; ``anti_windup`` as in the C code (off by default)."""

    measured, references, commands = tuple(MEASURED), tuple(REFERENCES), tuple(COMMANDS)
    inputs = tuple(name for name, _, _ in INPUTS)
{"" if sc is None else "    scheduling_variable = SCHEDULING_VARIABLE" + chr(10)}
    def __init__(self, anti_windup=False):
        self.anti_windup = bool(anti_windup)
        self.reset()

    def reset(self):
        """Back to the trim (zero state)."""
        self.x = [0.0] * len(A_MINUS_I)
{reset}{extra}
    def step(self, {sig}):
        """One sample: absolute measurements and references in, clipped absolute commands out."""
        x = self.x
{hold_py}{trims}        v = [ref[r] - meas[m] if r >= 0 else meas[m] - mtrim[m] for _, m, r in INPUTS]
        for o, (_, c, p) in enumerate(OUTPUTS):
            acc = 0.0
            for j in range(len(x)):
                acc += C[o][j] * x[j]
            for j in range(len(v)):
                acc += D[o][j] * v[j]
{blend}{after}        cmd, clipped = [], False
        for i in range(len(COMMANDS)):
            c = CMD_MIN[i] if u[i] < CMD_MIN[i] else (CMD_MAX[i] if u[i] > CMD_MAX[i] else u[i])
            cmd.append(c)
            clipped = clipped or c != u[i]
        xn = []
        for i in range(len(x)):
            acc = 0.0
            for j in range(len(x)):
                acc += A_MINUS_I[i][j] * x[j]
            for j in range(len(v)):
                acc += B[i][j] * v[j]
            xn.append(x[i] if self.anti_windup and clipped and SLOW[i] else x[i] + acc)
        self.x = xn
        return cmd
'''
