"""Compiled kernels of the exact engine (numba): prediction, queue, jumps, re-anchoring.

The hot paths of :class:`~hybrid_oc.closedform.machine.ClosedFormMachine` and of the
driver :func:`hybrid_oc.engines.exact.simulate_exact`, as loops over flat arrays: per
node, the coefficients of ``u_i`` on the u basis and a mask of the terms kept (the
pure-Python term lists), the CSR rows of the network, the edge filter coefficients, a
binary heap of ``(time, kind, seq, node, version)`` and output buffers. One call of
:func:`run_events` runs the event loop until the horizon, a stop, a full buffer or a batch
of jumps; between calls the driver only drains the buffers.

Bit for bit
-----------
Each kernel repeats the operations of the Python code it replaces in the same order, so
the compiled and the pure-Python engine (``ExactOptions(compiled=False)``) produce the
same event tables to the last bit (tests/test_exact_kernels.py runs both):

* scalar closed forms, the certified crossing search and the command expansion are the
  Python expressions, with ``math.exp``/``pow`` from the same C library (no fastmath, no
  contraction); the edge states, which the Python code evaluates with numpy's vector
  ``exp``/``power``, call numpy's own vector functions (:func:`vector_math_addresses`);
* sums that numpy computes run in numpy's order: ``np.add.reduceat`` along rows is
  ``a_0 + pairwise(a_1 ...)`` and ``sum`` along the basis is numpy's pairwise sum;
* matrix products that numpy hands to BLAS (the filter coefficients, the leader's
  product map) are the fused multiply-add chain that BLAS computes on this machine,
  checked once per machine (:func:`coefficient_probe`); where BLAS order cannot be
  reproduced (several leaders in one re-anchoring) and for the two numpy-vectorised
  helpers (``x`` of more than 32 nodes, the Remark 4 root isolation) the kernels call
  the Python function itself in an object-mode block.

Only the metric integral ``int |u|^2`` is summed in a different order (it does not
enter the events): it agrees with the pure-Python value to ~1e-15 relative.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, objmode, types
from numba.core import cgutils, imputils
from numba.core.imputils import lower_getattr_generic
from numba.core.typing.templates import AttributeTemplate, infer_getattr
from numba.experimental import structref
from numba.extending import intrinsic, models, register_model

from hybrid_oc.closedform.crossing import NO_PROGRESS_STEPS
from hybrid_oc.closedform.edges import first_overtake
from hybrid_oc.closedform.kernels_status import (
    RUN_BATCH,
    RUN_BUDGET,
    RUN_DONE,
    RUN_DRAIN,
    RUN_ERROR,
    RUN_PROJECTED,
    RUN_ZENO,
    STEPS_PER_BATCH,
)
from hybrid_oc.discrete_kernels import SMALL_SET, broadcast_rows, set_add, set_has, update_rows
from hybrid_oc.expoly import Basis, int_power

__all__ = [
    "KERNEL_FIELDS",
    "KernelState",
    "basis_integral_sums",
    "basis_values_probe",
    "coefficient_probe",
    "k_close_effort",
    "k_cycles",
    "k_eval_nodes",
    "k_jump",
    "k_recompute",
    "make_state",
    "product_probe",
    "row_sums_probe",
    "run_events",
    "vector_math_addresses",
]

CROSS, CHECK, KINK = 0, 1, 2

# stats counters (ClosedFormMachine.stats keys, in this order)
STAT_KEYS = (
    "node_recomputes",
    "predictions",
    "safe_steps",
    "root_solves",
    "newton_iterations",
    "closed_form_evaluations",
    "kink_searches",
    "kinks",
    "switches",
    "queue_compactions",
)
S_RECOMP, S_PRED, S_SAFE, S_ROOT, S_NEWTON, S_CFE, S_KSEARCH, S_KINKS, S_SWITCHES, S_COMPACT = range(10)

# float parameters
(
    F_DELTA,
    F_HORIZON,
    F_TIE,
    F_XTOL,
    F_KINK_WINDOW,
    F_LAM_MIN,
    F_TERM_TOL,
    F_ZENO_WINDOW,
    F_HALF,
    F_TAU,
    F_MU,
    F_LEVEL,
    F_DTHR,
    F_ETHR,
    F_PROJ_LIMIT,
) = range(15)
N_FPAR = 15
# integer parameters
(
    I_BUDGET,
    I_MAX_EVENTS,
    I_ZENO_JUMPS,
    I_PREDICT,
    I_INTEGRALS,
    I_HISTORY,
    I_HAS_EPS,
    I_EXCLUSION,
    I_ANY_ALG,
    I_CMD_CONST,
    I_COMPACT_AT,
    I_PROFILE,
    I_FMA_COEF,
    I_PROD_SEQ,
    I_NSW,
    I_VMATH,
    I_VEXP,
    I_VPOW,
    I_VPOW1,
    I_NPOW,
    I_NEXP,
    I_LANES,
    I_PROGRESS,
    I_MIN_PROJ,
    I_GEMV1,
    I_MAX_ITER,
) = range(26)
N_IPAR = 26
# float state
X_T, X_EFFORT, X_EFFORT_C, X_ERR_T, X_ERR_G, X_ERR_V, X_CMD_T = range(7)
N_FSC = 8
# integer state
(
    H_SIZE,
    H_SEQ,
    K_SW,
    N_EV,
    N_EV_TOTAL,
    N_OPS,
    N_JUMPS,
    NL_USED,
    EL_USED,
    STAMP,
    ERR_NODE,
    LAST_BATCH,
    H_COMPACT_AT,
    N_STEPS,
    LAST_STEPS,
) = range(15)
N_ISC = 15
# profile accumulators (cycle counts)
P_PRED, P_QUEUE, P_JMAP, P_UPDATE, P_PRED_IN_UPDATE, P_EFFORT, P_LOOP, P_ESTATE, P_ECOEF, P_XEVAL = range(10)
N_PROF = 12

# x_at by the scalar term loop up to this many nodes (machine.py does the same)
SCALAR_X_MAX = 32

_EPS4 = 4 * float(np.finfo(float).eps)
_FACT = np.array([float(math.factorial(k)) for k in range(171)])

#: The kernels' state: name and numba type of every array (the machine's own arrays,
#: shared by reference; all C-contiguous and writable).
KERNEL_FIELDS = (
    # network and roles (read only); einfo[e] = role | moving << 2 | law class << 3
    ("indptr", types.int64[::1]),
    ("src", types.int64[::1]),
    ("dst", types.int64[::1]),
    ("rev", types.int64[::1]),
    ("kf", types.float64[::1]),
    ("is_leader", types.boolean[::1]),
    ("einfo", types.int32[::1]),
    ("dep_ptr", types.int64[::1]),
    ("dep_nodes", types.int64[::1]),
    ("leaders", types.int64[::1]),
    # the law's filter closed form, tabulated per edge
    ("mode_cls", types.int64[:, ::1]),
    ("inp_cls", types.float64[:, :, ::1]),
    ("imap", types.float64[:, :, :, ::1]),
    ("imap2", types.float64[:, ::1]),
    ("imapT", types.float64[:, :, ::1]),
    ("w_qpow", types.int64[::1]),
    ("w_qexp", types.int64[::1]),
    # weight basis
    ("wlam", types.float64[::1]),
    ("wpw", types.float64[::1]),
    ("a_const", types.float64[::1]),
    ("a_peak_pos", types.float64[::1]),
    ("wD", types.float64[:, ::1]),
    # u basis, product map, command
    ("ulam", types.float64[::1]),
    ("upw", types.float64[::1]),
    ("ufact", types.float64[::1]),
    ("upos", types.boolean[::1]),
    ("term_cap", types.float64[::1]),
    ("weight_in_u", types.int64[::1]),
    ("prod_u", types.int64[::1]),
    ("pm", types.float64[:, ::1]),
    ("cmd_tab", types.float64[:, ::1]),
    ("cmd_idx", types.int64[::1]),
    ("switches", types.float64[::1]),
    # effort (int |u|^2): product keys of the u basis
    ("pair_key", types.int64[:, ::1]),
    ("elam", types.float64[::1]),
    ("epw", types.int64[::1]),
    ("efact", types.float64[::1]),
    ("egrp", types.int64[::1]),
    # discrete state
    ("xs", types.float64[::1]),
    ("phi", types.int64[::1]),
    ("excluded", types.boolean[::1]),
    ("recording", types.boolean[::1]),
    ("active", types.boolean[::1]),
    ("low", types.boolean[::1]),
    # node closed forms (views of the machine's node records: strided)
    ("node_anchor", types.float64[:]),
    ("x_anchor", types.float64[:]),
    ("u_coef", types.float64[:, :]),
    ("e0", types.float64[:]),
    ("xs_built", types.float64[:]),
    ("valid_until", types.float64[:]),
    ("version", types.int64[::1]),
    # edge closed forms (views of the machine's edge records: strided)
    ("edge_anchor", types.float64[:]),
    ("anchor_state", types.float64[:, :]),
    ("gamma_coef", types.float64[:, :]),
    ("theta_coef", types.float64[:, :]),
    ("weight_coef", types.float64[:, :]),
    ("maxpick", types.int64[::1]),
    ("el_key", types.int64[::1]),  # filter mode * 2 + low of each edge's last logged record
    # 4-ary heap of (time, kind, seq, node, version): rows (t, kind * 2^60 + seq, node * 2^32 +
    # version), one buffer seen as float (h_f[:, 0]) and as int (h_i[:, 1:])
    ("h_f", types.float64[:, ::1]),
    ("h_i", types.int64[:, ::1]),
    # output buffers
    ("ev_t", types.float64[::1]),
    ("ev_i", types.int64[::1]),
    ("ev_j", types.int64[::1]),
    ("ev_s", types.float64[::1]),
    ("ev_x", types.float64[::1]),
    ("ops", types.float64[:, ::1]),
    ("jt_ring", types.float64[::1]),
    ("nl_item", types.int64[::1]),
    ("nl_time", types.float64[::1]),
    ("nl_rows", types.float64[:, ::1]),
    ("el_item", types.int64[::1]),
    ("el_time", types.float64[::1]),
    ("el_rows", types.float64[:, ::1]),
    # work arrays
    ("mark_a", types.int64[::1]),
    ("mark_b", types.int64[::1]),
    ("mark_c", types.int64[::1]),
    ("mark_e", types.int64[::1]),
    ("buf_r", types.int64[::1]),
    ("buf_er", types.int64[::1]),
    ("buf_aff", types.int64[::1]),
    ("buf_chg", types.int64[::1]),
    ("buf_nodes", types.int64[::1]),
    ("buf_read", types.int64[::1]),
    ("buf_def_t", types.float64[::1]),
    ("buf_def_k", types.int64[::1]),
    ("buf_def_i", types.int64[::1]),
    ("buf_def_v", types.int64[::1]),
    ("f_xv", types.float64[::1]),
    ("f_sl", types.float64[::1]),
    ("f_xnew", types.float64[::1]),
    ("f_send", types.float64[::1]),
    ("f_kink", types.float64[::1]),
    ("buf_es", types.int64[::1]),
    ("w_la", types.float64[::1]),
    ("w_lb", types.float64[::1]),
    ("w_lr", types.float64[::1]),
    ("w_lr2", types.float64[::1]),
    ("w_sv", types.float64[::1]),
    ("w_spow", types.float64[::1]),
    ("w_spok", types.int64[::1]),
    ("w_nz", types.int64[::1]),
    ("w_gval", types.float64[::1]),
    ("w_gstamp", types.int64[::1]),
    ("act_old", types.boolean[::1]),
    ("low_old", types.boolean[::1]),
    ("w_row", types.float64[::1]),
    ("w_v", types.float64[::1]),
    ("w_pw", types.float64[::1]),
    ("w_c", types.float64[::1]),
    ("w_kout", types.float64[::1]),
    ("w_ival", types.float64[::1]),
    ("w_istamp", types.int64[::1]),
    ("one", types.int64[::1]),
    # parameters, scalars, counters
    ("fpar", types.float64[::1]),
    ("ipar", types.int64[::1]),
    ("fsc", types.float64[::1]),
    ("isc", types.int64[::1]),
    ("stats", types.int64[::1]),
    ("prof", types.float64[::1]),
    # Remark 4 max rows already decided in this re-anchoring (stamp, maximiser, kink)
    ("mx_mark", types.int64[::1]),
    ("mx_pick", types.int64[::1]),
    ("mx_kink", types.float64[::1]),
    # search steps of each node since its last re-anchoring (ExactOptions.max_iterations)
    ("search_steps", types.int64[::1]),
    # memo of the Remark 4 overtaking search (a pure function of d and s_hi): the bits of
    # each slot's key (d, s_hi), its result, whether it is filled; a scratch key
    ("ot_keys", types.int64[:, ::1]),
    ("ot_vals", types.float64[::1]),
    ("ot_full", types.boolean[::1]),
    ("w_okey", types.float64[::1]),
)

#: Slots of the overtaking-search memo (direct-mapped, a power of two; one slot where no
#: edge reads a Remark 4 max).
OT_SLOTS = 4096


@structref.register
class KernelStateType(types.StructRef):
    """numba type of :class:`KernelState`."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class KernelState(structref.StructRefProxy):
    """The kernels' state as one object (built by :func:`make_state`)."""


KERNEL_STATE_TYPE = KernelStateType(list(KERNEL_FIELDS))
structref.define_boxing(KernelStateType, KernelState)
_FIELD_TYPES = dict(KERNEL_FIELDS)


# --------------------------------------------------------------------------- unowned view
# A structref is reference counted, and numba keeps an atomic incref/decref pair of every
# structref argument of a function that makes any call (its pruning pass gives up), and of
# every array read from it into a local: at ~100 calls per event that was half of the
# event's cost. The kernels therefore pass a *view*: the raw pointer to the structref's
# payload, a type without reference count, whose array members are themselves unowned
# (no meminfo; the machine keeps the numpy arrays alive). Reading ``view.name`` loads the
# member in place.
class KernelViewType(types.Type):
    """numba type of the unowned view of a :class:`KernelState` (a payload pointer)."""

    def __init__(self) -> None:
        super().__init__(name="KernelView")


KERNEL_VIEW = KernelViewType()
register_model(KernelViewType)(models.OpaqueModel)


@infer_getattr
class _KernelViewAttributes(AttributeTemplate):
    key = KernelViewType

    def generic_resolve(self, typ, attr):
        return _FIELD_TYPES.get(attr)


@lower_getattr_generic(KernelViewType)
def _kernel_view_getattr(context, builder, typ, val, attr):
    model = context.data_model_manager[KERNEL_STATE_TYPE.get_data_type()]
    ptr = builder.bitcast(val, model.get_value_type().as_pointer())
    i32 = ir.IntType(32)
    field = builder.gep(ptr, [ir.Constant(i32, 0), ir.Constant(i32, model.get_field_position(attr))])
    # the members are never reassigned while a kernel runs: an invariant load, which LLVM
    # may hoist and merge across the stores into the arrays. Returned as a borrowed
    # reference: its incref pairs with the decref numba emits when the temporary dies, so
    # the pruning pass removes both; where it cannot, the member is unowned (no meminfo)
    # and the pair costs two null checks, not two atomic operations
    value = builder.load(field)
    value.set_metadata("invariant.load", builder.module.add_metadata([]))
    return imputils.impl_ret_borrowed(context, builder, _FIELD_TYPES[attr], value)


@intrinsic
def view_of(typingctx, state):
    """The unowned view of a :class:`KernelState` (valid while the state lives)."""

    def codegen(context, builder, signature, args):
        st = cgutils.create_struct_proxy(signature.args[0])(context, builder, value=args[0])
        return builder.bitcast(context.nrt.meminfo_data(builder, st.meminfo), ir.IntType(8).as_pointer())

    return KERNEL_VIEW(state), codegen


@intrinsic
def unowned(typingctx, arr):
    """The same array without its meminfo (the view's members are unowned)."""

    def codegen(context, builder, signature, args):
        aty = signature.args[0]
        a = context.make_array(aty)(context, builder, value=args[0])
        out = context.make_array(aty)(context, builder)
        out.meminfo = ir.Constant(a.meminfo.type, None)
        out.parent = ir.Constant(a.parent.type, None)
        out.nitems = a.nitems
        out.itemsize = a.itemsize
        out.data = a.data
        out.shape = a.shape
        out.strides = a.strides
        return out._getvalue()

    return arr(arr), codegen


@njit(cache=True)
def make_state(arrays):  # pragma: no cover - compiled
    """A :class:`KernelState` from the arrays, in the order of :data:`KERNEL_FIELDS` (unowned:
    the caller keeps the arrays alive)."""
    st = structref.new(KERNEL_STATE_TYPE)
    st.indptr = unowned(arrays[0])
    st.src = unowned(arrays[1])
    st.dst = unowned(arrays[2])
    st.rev = unowned(arrays[3])
    st.kf = unowned(arrays[4])
    st.is_leader = unowned(arrays[5])
    st.einfo = unowned(arrays[6])
    st.dep_ptr = unowned(arrays[7])
    st.dep_nodes = unowned(arrays[8])
    st.leaders = unowned(arrays[9])
    st.mode_cls = unowned(arrays[10])
    st.inp_cls = unowned(arrays[11])
    st.imap = unowned(arrays[12])
    st.imap2 = unowned(arrays[13])
    st.imapT = unowned(arrays[14])
    st.w_qpow = unowned(arrays[15])
    st.w_qexp = unowned(arrays[16])
    st.wlam = unowned(arrays[17])
    st.wpw = unowned(arrays[18])
    st.a_const = unowned(arrays[19])
    st.a_peak_pos = unowned(arrays[20])
    st.wD = unowned(arrays[21])
    st.ulam = unowned(arrays[22])
    st.upw = unowned(arrays[23])
    st.ufact = unowned(arrays[24])
    st.upos = unowned(arrays[25])
    st.term_cap = unowned(arrays[26])
    st.weight_in_u = unowned(arrays[27])
    st.prod_u = unowned(arrays[28])
    st.pm = unowned(arrays[29])
    st.cmd_tab = unowned(arrays[30])
    st.cmd_idx = unowned(arrays[31])
    st.switches = unowned(arrays[32])
    st.pair_key = unowned(arrays[33])
    st.elam = unowned(arrays[34])
    st.epw = unowned(arrays[35])
    st.efact = unowned(arrays[36])
    st.egrp = unowned(arrays[37])
    st.xs = unowned(arrays[38])
    st.phi = unowned(arrays[39])
    st.excluded = unowned(arrays[40])
    st.recording = unowned(arrays[41])
    st.active = unowned(arrays[42])
    st.low = unowned(arrays[43])
    st.node_anchor = unowned(arrays[44])
    st.x_anchor = unowned(arrays[45])
    st.u_coef = unowned(arrays[46])
    st.e0 = unowned(arrays[47])
    st.xs_built = unowned(arrays[48])
    st.valid_until = unowned(arrays[49])
    st.version = unowned(arrays[50])
    st.edge_anchor = unowned(arrays[51])
    st.anchor_state = unowned(arrays[52])
    st.gamma_coef = unowned(arrays[53])
    st.theta_coef = unowned(arrays[54])
    st.weight_coef = unowned(arrays[55])
    st.maxpick = unowned(arrays[56])
    st.el_key = unowned(arrays[57])
    st.h_f = unowned(arrays[58])
    st.h_i = unowned(arrays[59])
    st.ev_t = unowned(arrays[60])
    st.ev_i = unowned(arrays[61])
    st.ev_j = unowned(arrays[62])
    st.ev_s = unowned(arrays[63])
    st.ev_x = unowned(arrays[64])
    st.ops = unowned(arrays[65])
    st.jt_ring = unowned(arrays[66])
    st.nl_item = unowned(arrays[67])
    st.nl_time = unowned(arrays[68])
    st.nl_rows = unowned(arrays[69])
    st.el_item = unowned(arrays[70])
    st.el_time = unowned(arrays[71])
    st.el_rows = unowned(arrays[72])
    st.mark_a = unowned(arrays[73])
    st.mark_b = unowned(arrays[74])
    st.mark_c = unowned(arrays[75])
    st.mark_e = unowned(arrays[76])
    st.buf_r = unowned(arrays[77])
    st.buf_er = unowned(arrays[78])
    st.buf_aff = unowned(arrays[79])
    st.buf_chg = unowned(arrays[80])
    st.buf_nodes = unowned(arrays[81])
    st.buf_read = unowned(arrays[82])
    st.buf_def_t = unowned(arrays[83])
    st.buf_def_k = unowned(arrays[84])
    st.buf_def_i = unowned(arrays[85])
    st.buf_def_v = unowned(arrays[86])
    st.f_xv = unowned(arrays[87])
    st.f_sl = unowned(arrays[88])
    st.f_xnew = unowned(arrays[89])
    st.f_send = unowned(arrays[90])
    st.f_kink = unowned(arrays[91])
    st.buf_es = unowned(arrays[92])
    st.w_la = unowned(arrays[93])
    st.w_lb = unowned(arrays[94])
    st.w_lr = unowned(arrays[95])
    st.w_lr2 = unowned(arrays[96])
    st.w_sv = unowned(arrays[97])
    st.w_spow = unowned(arrays[98])
    st.w_spok = unowned(arrays[99])
    st.w_nz = unowned(arrays[100])
    st.w_gval = unowned(arrays[101])
    st.w_gstamp = unowned(arrays[102])
    st.act_old = unowned(arrays[103])
    st.low_old = unowned(arrays[104])
    st.w_row = unowned(arrays[105])
    st.w_v = unowned(arrays[106])
    st.w_pw = unowned(arrays[107])
    st.w_c = unowned(arrays[108])
    st.w_kout = unowned(arrays[109])
    st.w_ival = unowned(arrays[110])
    st.w_istamp = unowned(arrays[111])
    st.one = unowned(arrays[112])
    st.fpar = unowned(arrays[113])
    st.ipar = unowned(arrays[114])
    st.fsc = unowned(arrays[115])
    st.isc = unowned(arrays[116])
    st.stats = unowned(arrays[117])
    st.prof = unowned(arrays[118])
    st.mx_mark = unowned(arrays[119])
    st.mx_pick = unowned(arrays[120])
    st.mx_kink = unowned(arrays[121])
    st.search_steps = unowned(arrays[122])
    st.ot_keys = unowned(arrays[123])
    st.ot_vals = unowned(arrays[124])
    st.ot_full = unowned(arrays[125])
    st.w_okey = unowned(arrays[126])
    return st


# --------------------------------------------------------------------------- intrinsics
@intrinsic
def fma(typingctx, a, b, c):
    """``a * b + c`` with one rounding (``llvm.fma``), as BLAS computes its products."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@intrinsic
def cycles(typingctx):
    """The CPU's time-stamp counter (for the per-phase profile; ``ExactOptions(profile=True)``)."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        fn = builder.module.declare_intrinsic(
            "llvm.readcyclecounter", (), ir.FunctionType(ir.IntType(64), [])
        )
        return builder.call(fn, [])

    return sig, codegen


@intrinsic
def prefetch(typingctx, arr, i):
    """A read prefetch of the cache line holding ``arr[i]`` (``llvm.prefetch``; a hint that
    changes no value): the next event's records are fetched while this one is computed."""
    sig = types.void(arr, i)

    def codegen(context, builder, signature, args):
        aty = signature.args[0]
        a = context.make_array(aty)(context, builder, value=args[0])
        idx = [args[1]] + [ir.Constant(ir.IntType(64), 0)] * (aty.ndim - 1)
        ptr = cgutils.get_item_pointer(context, builder, aty, a, idx, wraparound=False)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = builder.module.declare_intrinsic("llvm.prefetch", [i8p], fnty)
        builder.call(fn, [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return sig, codegen


@intrinsic
def vcall1(typingctx, fptr, x):
    """Lane 0 of ``f(<x, 0, ..., 0>)`` for the 8-lane double function at address ``fptr``."""
    sig = types.float64(types.int64, types.float64)

    def codegen(context, builder, signature, args):
        v8 = ir.VectorType(ir.DoubleType(), 8)
        fn = builder.inttoptr(args[0], ir.FunctionType(v8, [v8]).as_pointer())
        lane0 = ir.Constant(ir.IntType(32), 0)
        vec = builder.insert_element(ir.Constant(v8, [0.0] * 8), args[1], lane0)
        return builder.extract_element(builder.call(fn, [vec]), lane0)

    return sig, codegen


@intrinsic
def vcall2(typingctx, fptr, x, y):
    """Lane 0 of ``f(<x, 0, ...>, <y, 0, ...>)`` (see :func:`vcall1`)."""
    sig = types.float64(types.int64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        v8 = ir.VectorType(ir.DoubleType(), 8)
        fn = builder.inttoptr(args[0], ir.FunctionType(v8, [v8, v8]).as_pointer())
        lane0 = ir.Constant(ir.IntType(32), 0)
        zero = ir.Constant(v8, [0.0] * 8)
        a = builder.insert_element(zero, args[1], lane0)
        b = builder.insert_element(zero, args[2], lane0)
        return builder.extract_element(builder.call(fn, [a, b]), lane0)

    return sig, codegen


@intrinsic
def vcall_lanes(typingctx, fptr, a, b, out):
    """``out[:8] = f(a[:8])`` (``b`` unused) or ``f(a[:8], b[:8])`` for the 8-lane double
    function at address ``fptr``; ``b`` is ``None`` for a one-argument function."""
    two = not isinstance(b, types.NoneType)
    sig = types.void(types.int64, a, b, out)

    def codegen(context, builder, signature, args):
        v8 = ir.VectorType(ir.DoubleType(), 8)

        def lanes(ty, val):
            arr = context.make_array(ty)(context, builder, val)
            return builder.bitcast(arr.data, v8.as_pointer())

        va = builder.load(lanes(signature.args[1], args[1]), align=8)
        argv = [va]
        if two:
            argv.append(builder.load(lanes(signature.args[2], args[2]), align=8))
        fn = builder.inttoptr(args[0], ir.FunctionType(v8, [v8] * len(argv)).as_pointer())
        builder.store(builder.call(fn, argv), lanes(signature.args[3], args[3]), align=8)
        return context.get_dummy_value()

    return sig, codegen


def vector_math_addresses() -> tuple[int, int]:
    """Addresses of numpy's own 8-lane ``exp`` and ``pow`` (Intel SVML, which numpy uses
    for float64 ``np.exp``/``np.power`` on AVX512-SKX machines), or ``(0, 0)``.

    The edge states of the Python path are numpy expressions; calling the same vector
    functions reproduces them bit for bit (the kernels check it,
    :func:`basis_values_probe`). The address is passed at run time, so the cached
    kernels stay valid across processes.
    """
    import ctypes

    import numpy._core._multiarray_umath as umath

    try:
        lib = ctypes.CDLL(umath.__file__)
        fe = ctypes.cast(lib.__svml_exp8_ha, ctypes.c_void_p).value or 0
        fp = ctypes.cast(lib.__svml_pow8_ha, ctypes.c_void_p).value or 0
    except (OSError, AttributeError):
        return 0, 0
    return (fe, fp) if fe and fp else (0, 0)


# --------------------------------------------------------------------------- Python helpers
_BASES: dict = {}


def _basis(lam: np.ndarray, pw: np.ndarray) -> Basis:
    key = (tuple(float(v) for v in lam), tuple(int(v) for v in pw))
    b = _BASES.get(key)
    if b is None:
        b = _BASES[key] = Basis(list(zip(key[0], key[1], strict=True)))
    return b


def dense_x(nodes, t, x_anchor, node_anchor, u_coef, lam, pw) -> np.ndarray:
    """``x_i(t)`` of many nodes at once (numpy; :meth:`ClosedFormMachine.x_dense`)."""
    s = t - node_anchor[nodes]
    b = _basis(lam, pw)
    return np.ascontiguousarray(
        x_anchor[nodes] + np.einsum("nb,nb->n", u_coef[nodes], b.integrals(s)), dtype=float
    )


def single_row_coefficients(inputs: np.ndarray, input_map: np.ndarray) -> np.ndarray:
    """``FilterClosedForm.coefficients`` of one edge (``inputs @ input_map`` by numpy: for
    one row numpy calls BLAS's matrix-vector product, whose order the kernels do not
    reproduce)."""
    return np.ascontiguousarray((inputs.reshape(1, -1) @ input_map).reshape(-1))


def product_rows(kout: np.ndarray, pm: np.ndarray) -> np.ndarray:
    """``kout @ product_map`` through numpy (BLAS), for several leaders at once."""
    return np.ascontiguousarray(kout @ pm)


# --------------------------------------------------------------------------- scalar helpers
@njit(cache=True, inline="always")
def pymax(a, b):
    """Python's ``max(a, b)`` (the first unless the second is greater)."""
    return b if b > a else a


@njit(cache=True, inline="always")
def pymin(a, b):
    """Python's ``min(a, b)`` (the first unless the second is smaller)."""
    return b if b < a else a


@njit(cache=True)
def _pairwise_block(a, lo, n):  # pragma: no cover - compiled
    """numpy's ``pairwise_sum`` for ``n <= 128`` terms ``a[lo : lo + n]``."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    top = n - (n % 8)
    while i < top:
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, inline="always")
def pairwise(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise sum of ``a[lo : lo + n]`` (inlined for fewer than 8 terms)."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    return _pairwise_big(a, lo, n)


@njit(cache=True)
def _pairwise_big(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise sum of ``a[lo : lo + n]``: blocks of at most 128 terms, halves
    (rounded to multiples of 8) above. Post-order on an explicit stack (numba's cache
    does not support recursion)."""
    if n <= 128:
        return _pairwise_block(a, lo, n)
    st_lo = np.empty(64, dtype=np.int64)
    st_n = np.empty(64, dtype=np.int64)
    st_stage = np.zeros(64, dtype=np.int64)  # 0 fresh, 1 left child running, 2 right child running
    st_left = np.empty(64)
    sp = 0
    st_lo[0] = lo
    st_n[0] = n
    ret = 0.0
    have = False
    while sp >= 0:
        if have:
            if st_stage[sp] == 1:
                st_left[sp] = ret
                st_stage[sp] = 2
                k = st_n[sp]
                n2 = k // 2
                n2 -= n2 % 8
                sp += 1
                st_lo[sp] = st_lo[sp - 1] + n2
                st_n[sp] = k - n2
                st_stage[sp] = 0
                have = False
            else:
                ret = st_left[sp] + ret
                sp -= 1
            continue
        k = st_n[sp]
        if k <= 128:
            ret = _pairwise_block(a, st_lo[sp], k)
            sp -= 1
            have = True
            continue
        n2 = k // 2
        n2 -= n2 % 8
        st_stage[sp] = 1
        sp += 1
        st_lo[sp] = st_lo[sp - 1]
        st_n[sp] = n2
        st_stage[sp] = 0
    return ret


@njit(cache=True, inline="always")
def reduceat_sum(a, n):  # pragma: no cover - compiled
    """``np.add.reduceat`` of a block of ``n >= 1`` rows, one column: ``a0 + pairwise(rest)``."""
    if n == 1:
        return a[0]
    return a[0] + pairwise(a, 1, n - 1)


@njit(cache=True)
def reg_gamma(p, x, ex):  # pragma: no cover - compiled
    """:func:`hybrid_oc.expoly.reg_gamma`, the same operations."""
    if p == 0:
        return -math.expm1(-x)
    if x > 1.0:
        if ex == 0.0:
            return 1.0  # 1 - 0 * acc, acc finite
        t = 1.0
        acc = 1.0
        for k in range(1, p + 1):
            t *= x / k
            acc += t
        return 1.0 - ex * acc
    a = p + 1
    term = 1.0
    acc = 1.0
    k = 1
    while term > 1e-17 * acc:
        term *= x / (a + k)
        acc += term
        k += 1
    return x ** float(a) * ex / _FACT[a] * acc


# --------------------------------------------------------------------------- node closed forms
@njit(cache=True, inline="always")
def kept(ks, i, b):
    """Whether term ``b`` is in node ``i``'s term list (``recompute``'s ``keep``: a term whose
    contribution stays below ``term_tol`` is dropped), from the coefficient itself."""
    v = ks.u_coef[i, b]
    return (abs(v) * ks.term_cap[b] > ks.fpar[F_TERM_TOL]) or (v != 0 and not ks.upos[b])


#: :func:`hybrid_oc.expoly.int_power` compiled (the one implementation): ``x ** p`` for
#: an integral ``p >= 0``, ``x`` and the correctly rounded ``x * x`` for ``p = 1, 2``.
ipow = njit(cache=True, inline="always")(int_power)


@njit(cache=True)
def vpow1_probe(x, fp):  # pragma: no cover - compiled
    """Whether numpy's vector ``pow(x, 1)`` gives ``x`` for every ``x``."""
    for i in range(x.size):
        if vcall2(fp, x[i], 1.0) != x[i]:
            return False
    return True


@njit(cache=True)
def node_eval(ks, i, s):  # pragma: no cover - compiled
    """``(x_i - xs_i, u_i)`` at ``s`` after node ``i``'s anchor: ``error_and_rate``.

    ``s**p`` and ``exp(-lam s)`` are computed once per call (the same arguments give the
    same bits). Arrays are read through ``ks`` in place (a local alias of a struct
    member costs an atomic reference-count pair per call).
    """
    x = ks.e0[i]
    u = 0.0
    ks.isc[STAMP] += 1
    stamp = ks.isc[STAMP]
    last_lam = -1.0
    ex = 1.0
    for b in range(ks.ulam.size):
        if not kept(ks, i, b):
            continue
        lam = ks.ulam[b]
        p = ks.upw[b]
        c = ks.u_coef[i, b]
        if p != 0.0:
            ip = int(p)
            if ks.w_spok[ip] != stamp:
                ks.w_spow[ip] = ipow(s, p)
                ks.w_spok[ip] = stamp
            sp = ks.w_spow[ip]
        else:
            sp = 1.0
        if lam == 0.0:
            u += c * sp
            x += c * sp * s / (p + 1.0)
        else:
            xx = lam * s
            if lam != last_lam:
                ex = math.exp(-xx)
                last_lam = lam
            u += c * sp * ex
            x += c * ks.ufact[b] * reg_gamma(int(p), xx, ex)
    return x, u


@njit(cache=True)
def node_eval_at_anchor(ks, i):  # pragma: no cover - compiled
    """:func:`node_eval` at ``s = 0`` (a prediction right after the re-anchoring), the same
    bits without the exponentials and powers: there ``s**p`` is ``0.0`` for ``p >= 1``,
    ``exp(-0.0) = 1`` and every incomplete gamma is ``+0.0`` (``-expm1(-0.0)`` for
    ``p = 0``, the series' ``0.0 ** (p + 1)`` otherwise), so each term adds the same signed
    zero or coefficient as the general loop."""
    x = ks.e0[i]
    u = 0.0
    for b in range(ks.ulam.size):
        if not kept(ks, i, b):
            continue
        p = ks.upw[b]
        c = ks.u_coef[i, b]
        sp = 0.0 if p != 0.0 else 1.0
        if ks.ulam[b] == 0.0:
            u += c * sp
            x += c * sp * 0.0 / (p + 1.0)
        else:
            u += c * sp * 1.0
            x += c * ks.ufact[b] * 0.0
    return x, u


@njit(cache=True)
def bound(ks, i, s1, s2):  # pragma: no cover - compiled
    """``B2 >= max |u_i'|`` on ``[s1, s2]`` (``CrossingSearch._bound``).

    Memo of the previous term's ``m_p`` (the next term's ``m_q`` is the same expression
    when the clamp points agree) and of the last exponential.
    """
    b = 0.0
    prev_lam = -1.0
    prev_p = -1.0
    prev_pt = -1.0
    prev_m = 0.0
    e_lam = -1.0
    e_pt = -1.0
    e_val = 0.0
    for q in range(ks.ulam.size):
        if not kept(ks, i, q):
            continue
        lam = ks.ulam[q]
        p = ks.upw[q]
        c = ks.u_coef[i, q]
        if lam == 0.0:
            if p != 0.0:
                b += abs(c) * p * ipow(s2, p - 1.0)
            continue
        sp = pymin(pymax(p / lam, s1), s2)
        if not (lam == e_lam and sp == e_pt):
            e_val = math.exp(-lam * sp)
            e_lam, e_pt = lam, sp
        m_p = ipow(sp, p) * e_val
        if p != 0.0:
            sq = pymin(pymax((p - 1.0) / lam, s1), s2)
            if lam == prev_lam and p - 1.0 == prev_p and sq == prev_pt:
                m_q = prev_m
            else:
                if not (lam == e_lam and sq == e_pt):
                    e_val = math.exp(-lam * sq)
                    e_lam, e_pt = lam, sq
                m_q = ipow(sq, p - 1.0) * e_val
            b += abs(c) * (p * m_q + lam * m_p)
        else:
            b += abs(c) * lam * m_p
        prev_lam, prev_p, prev_pt, prev_m = lam, p, sp, m_p
    return b


# --------------------------------------------------------------------------- heap
_KIND_SHIFT = 2**60
_NODE_SHIFT = 2**32


@njit(cache=True)
def _sift_down(ks, k, size):  # pragma: no cover - compiled
    """Move the entry at ``k`` down to its place in the 4-ary heap (hole method)."""
    t = ks.h_f[k, 0]
    key = ks.h_i[k, 1]
    nv = ks.h_i[k, 2]
    while True:
        c = 4 * k + 1
        if c >= size:
            break
        best = c
        tb = ks.h_f[c, 0]
        kb = ks.h_i[c, 1]
        for d in range(c + 1, min(c + 4, size)):
            td = ks.h_f[d, 0]
            if td < tb or (td == tb and ks.h_i[d, 1] < kb):
                best = d
                tb = td
                kb = ks.h_i[d, 1]
        if tb < t or (tb == t and kb < key):
            ks.h_f[k, 0] = tb
            ks.h_i[k, 1] = kb
            ks.h_i[k, 2] = ks.h_i[best, 2]
            k = best
        else:
            break
    ks.h_f[k, 0] = t
    ks.h_i[k, 1] = key
    ks.h_i[k, 2] = nv


@njit(cache=True)
def heap_push(ks, t, kind, node, ver):  # pragma: no cover - compiled
    """``EventQueue.push``: ``(t, kind, seq, node, version)``, ``seq`` increasing."""
    ks.isc[H_SEQ] += 1
    k = ks.isc[H_SIZE]
    if k >= ks.h_f.shape[0]:
        raise RuntimeError("exact-engine kernel: event queue capacity exceeded")
    ks.isc[H_SIZE] = k + 1
    key = kind * _KIND_SHIFT + ks.isc[H_SEQ]
    nv = node * _NODE_SHIFT + ver
    while k > 0:
        p = (k - 1) >> 2
        tp = ks.h_f[p, 0]
        if t < tp or (t == tp and key < ks.h_i[p, 1]):
            ks.h_f[k, 0] = tp
            ks.h_i[k, 1] = ks.h_i[p, 1]
            ks.h_i[k, 2] = ks.h_i[p, 2]
            k = p
        else:
            break
    ks.h_f[k, 0] = t
    ks.h_i[k, 1] = key
    ks.h_i[k, 2] = nv


@njit(cache=True, inline="always")
def heap_head_valid(ks):
    nv = ks.h_i[0, 2]
    node = nv // _NODE_SHIFT
    return nv - node * _NODE_SHIFT == ks.version[node]


@njit(cache=True)
def heap_pop(ks):  # pragma: no cover - compiled
    """``EventQueue.pop``: the smallest entry ``(t, kind, node, version)``."""
    t = ks.h_f[0, 0]
    key = ks.h_i[0, 1]
    nv = ks.h_i[0, 2]
    kind = key // _KIND_SHIFT
    node = nv // _NODE_SHIFT
    ver = nv - node * _NODE_SHIFT
    last = ks.isc[H_SIZE] - 1
    ks.isc[H_SIZE] = last
    if last > 0:
        ks.h_f[0, 0] = ks.h_f[last, 0]
        ks.h_i[0, 1] = ks.h_i[last, 1]
        ks.h_i[0, 2] = ks.h_i[last, 2]
        _sift_down(ks, 0, last)
    return t, kind, node, ver


@njit(cache=True)
def heap_drop_stale_head(ks):  # pragma: no cover - compiled
    while ks.isc[H_SIZE] > 0 and not heap_head_valid(ks):
        heap_pop(ks)


@njit(cache=True)
def heap_compact(ks):  # pragma: no cover - compiled
    """``EventQueue.compact``: drop every stale entry (the pop order is unchanged)."""
    size = ks.isc[H_SIZE]
    k = 0
    for q in range(size):
        nv = ks.h_i[q, 2]
        node = nv // _NODE_SHIFT
        if nv - node * _NODE_SHIFT == ks.version[node]:
            ks.h_f[k, 0] = ks.h_f[q, 0]
            ks.h_i[k, 1] = ks.h_i[q, 1]
            ks.h_i[k, 2] = ks.h_i[q, 2]
            k += 1
    ks.isc[H_SIZE] = k
    for q in range(k // 4, -1, -1):
        _sift_down(ks, q, k)


# --------------------------------------------------------------------------- crossing search
@njit(cache=True)
def newton(ks, i, lo, hi, sig, f_hi, fp_hi):  # pragma: no cover - compiled
    """``CrossingSearch._newton``."""
    ks.stats[S_ROOT] += 1
    delta = ks.fpar[F_DELTA]
    xtol = ks.fpar[F_XTOL] + _EPS4 * abs(ks.node_anchor[i] + hi)
    if fp_hi > 0 and f_hi <= fp_hi * xtol:
        return hi
    s = hi - f_hi / fp_hi if fp_hi > 0 else 0.5 * (lo + hi)
    if not (lo < s < hi):
        s = 0.5 * (lo + hi)
    for _ in range(100):
        ks.stats[S_NEWTON] += 1
        ee, vv = node_eval(ks, i, s)
        ks.stats[S_CFE] += 1
        f = sig * ee - delta
        fp = sig * vv
        if f == 0.0:
            return s
        if f < 0:
            lo = s
        else:
            hi, f_hi, fp_hi = s, f, fp
        s_new = s - f / fp if fp > 0 else 0.5 * (lo + hi)
        if not (lo < s_new < hi):
            s_new = hi - f_hi / fp_hi if fp_hi > 0 else 0.5 * (lo + hi)
            if not (lo < s_new < hi):
                s_new = 0.5 * (lo + hi)
        if abs(s_new - s) <= xtol or hi - lo <= xtol:
            return pymin(pymax(s_new, lo), hi)
        s = s_new
    return s


@njit(cache=True)
def predict(ks, i, t_from):  # pragma: no cover - compiled
    """``CrossingSearch._predict``: push node ``i``'s next crossing (or a check point).

    Returns 0, or 1 when the search stalls (``ks.isc[ERR_NODE]``, ``ks.fsc[X_ERR_*]``
    describe it; the driver raises the same ``SimulationError`` as the Python code).
    """
    prof = ks.ipar[I_PROFILE] != 0
    c0 = cycles() if prof else 0
    ks.stats[S_PRED] += 1
    delta = ks.fpar[F_DELTA]
    ta = ks.node_anchor[i]
    s = t_from - ta
    s_end = ks.valid_until[i] - ta
    e0 = ks.e0[i]
    ver = ks.version[i]
    nk = 0
    first = -1
    for b in range(ks.ulam.size):
        if kept(ks, i, b):
            nk += 1
            if first < 0:
                first = b
    status = 0
    if nk == 0:
        pass
    elif nk == 1 and ks.ulam[first] == 0.0 and ks.upw[first] == 0.0:
        # affine: x_i - xs_i = e0 + c s, crossing in closed form
        c = ks.u_coef[i, first]
        root = ((delta if c > 0 else -delta) - e0) / c
        if root < s_end:
            ks.stats[S_ROOT] += 1
            heap_push(ks, ta + pymax(root, s), CROSS, i, ver)
    else:
        at_anchor = s == 0.0 and math.copysign(1.0, s) > 0.0  # ipow(-0.0, 1) is -0.0
        e, v = node_eval_at_anchor(ks, i) if at_anchor else node_eval(ks, i, s)
        ks.stats[S_CFE] += 1
        done = False
        steps = 0
        # CrossingSearch._count_step: park only with progress in absolute time
        while steps < ks.ipar[I_BUDGET] or not (ta + s > t_from):
            ks.search_steps[i] += 1
            if steps >= ks.ipar[I_BUDGET] + NO_PROGRESS_STEPS or ks.search_steps[i] > ks.ipar[I_MAX_ITER]:
                ks.isc[ERR_NODE] = i
                ks.fsc[X_ERR_T] = ta + s
                ks.fsc[X_ERR_G] = delta - abs(e)
                ks.fsc[X_ERR_V] = v
                status = 1
                done = True
                break
            steps += 1
            if s >= s_end:
                done = True
                break
            av = abs(v)
            sig = 1.0 if (v > 0 or (v == 0 and e >= 0)) else -1.0
            dist = delta - sig * e
            if dist <= 0.0:
                heap_push(ks, ta + s, CROSS, i, ver)
                done = True
                break
            hn = dist / av if av > 0 else math.inf
            hb = pymin(1.25 * hn, s_end - s)
            B2 = bound(ks, i, s, s + hb)
            if av > B2 * hb:
                s_try = s + pymin(hn, hb)
                if not (s_try > s):
                    heap_push(ks, ta + s, CROSS, i, ver)
                    done = True
                    break
                e2, v2 = node_eval(ks, i, s_try)
                ks.stats[S_CFE] += 1
                f2 = sig * e2 - delta
                if f2 >= 0:
                    root = newton(ks, i, s, s_try, sig, f2, sig * v2)
                    heap_push(ks, ta + root, CROSS, i, ver)
                    done = True
                    break
                s, e, v = s_try, e2, v2
                continue
            ks.stats[S_SAFE] += 1
            g = delta - abs(e)
            if B2 > 0:
                h = 2.0 * g / (av + math.sqrt(av * av + 2.0 * B2 * g))
            else:
                h = g / av if av > 0 else math.inf
            h = pymin(h, hb)
            if not (s + h > s):
                ks.isc[ERR_NODE] = i
                ks.fsc[X_ERR_T] = ta + s
                ks.fsc[X_ERR_G] = g
                ks.fsc[X_ERR_V] = v
                status = 1
                done = True
                break
            s = s + h
            e, v = node_eval(ks, i, s)
            ks.stats[S_CFE] += 1
        if not done:
            heap_push(ks, ta + s, CHECK, i, ver)
    if prof:
        ks.prof[P_PRED] += cycles() - c0
    return status


# --------------------------------------------------------------------------- edges
@njit(cache=True)
def edge_states(ks, edges, ne, t):  # pragma: no cover - compiled
    """``EdgeFilterForms._edge_state`` for ``edges[:ne]``: move their anchors to ``t``.

    ``Basis.values``, ``s**pw * np.exp(-lam * s)``, with numpy's own vector functions: the
    lanes of one call hold several edges' arguments (each lane's result depends on its
    own argument only). ``pow(s, 0) = 1`` and ``exp(-0) = 1`` exactly (IEEE), so those
    lanes are skipped, as are ``pow(s, 1)`` where numpy gives ``s`` (checked) and repeated
    ``exp`` arguments of one edge (equal rates). ``w_qpow[q]``/``w_qexp[q]``: term ``q``'s
    lane among an edge's pow/exp lanes (-1: none). A vector call computes 8 lanes; a
    basis with more than 8 lanes per edge (close filter rates written confluently) takes
    several calls per edge, over lane buffers padded to a multiple of 8.
    """
    nbw = ks.wlam.size
    npw = ks.ipar[I_NPOW]
    ng = ks.ipar[I_NEXP]
    blk = ks.ipar[I_LANES]
    for b0 in range(0, ne, blk):
        nk = min(blk, ne - b0)
        for kk in range(nk):
            ks.w_sv[kk] = t - ks.edge_anchor[edges[b0 + kk]]
        if ks.ipar[I_VMATH] != 0:
            if npw > 0:
                for kk in range(nk):
                    for q in range(nbw):
                        j = ks.w_qpow[q]
                        if j >= 0:
                            ks.w_la[kk * npw + j] = ks.w_sv[kk]
                            ks.w_lb[kk * npw + j] = ks.wpw[q]
                # lanes past this block's own hold earlier arguments (a negative exp
                # argument there sends the vector pow down its slow special-case path)
                for j in range(nk * npw, (nk * npw + 7) // 8 * 8):
                    ks.w_la[j] = 2.0
                    ks.w_lb[j] = 2.0
                for off in range(0, nk * npw, 8):  # 8 lanes per call
                    vcall_lanes(ks.ipar[I_VPOW], ks.w_la[off:], ks.w_lb[off:], ks.w_lr[off:])
            if ng > 0:
                for kk in range(nk):
                    for q in range(nbw):
                        j = ks.w_qexp[q]
                        if j >= 0:
                            ks.w_la[kk * ng + j] = -ks.wlam[q] * ks.w_sv[kk]
                for j in range(nk * ng, (nk * ng + 7) // 8 * 8):
                    ks.w_la[j] = -1.0
                for off in range(0, nk * ng, 8):
                    vcall_lanes(ks.ipar[I_VEXP], ks.w_la[off:], None, ks.w_lr2[off:])
            for kk in range(nk):
                e = edges[b0 + kk]
                sk = ks.w_sv[kk]
                for q in range(nbw):
                    jp = ks.w_qpow[q]
                    je = ks.w_qexp[q]
                    pq = ks.w_lr[kk * npw + jp] if jp >= 0 else (1.0 if ks.wpw[q] == 0.0 else sk)
                    eq = ks.w_lr2[kk * ng + je] if je >= 0 else 1.0
                    ks.w_v[q] = pq * eq
                _edge_state_sums(ks, e, nbw, t)
        else:
            for kk in range(nk):
                e = edges[b0 + kk]
                sk = ks.w_sv[kk]
                for q in range(nbw):
                    ks.w_v[q] = sk ** ks.wpw[q] * math.exp(-ks.wlam[q] * sk)
                _edge_state_sums(ks, e, nbw, t)


@njit(cache=True, inline="always")
def _edge_state_sums(ks, e, nbw, t):  # pragma: no cover - compiled
    """``(coef * B).sum(1)`` of the three filter variables (numpy's pairwise order)."""
    if nbw < 8:
        g = -0.0
        th = -0.0
        a = -0.0
        for q in range(nbw):
            v = ks.w_v[q]
            g += ks.gamma_coef[e, q] * v
            th += ks.theta_coef[e, q] * v
            a += ks.weight_coef[e, q] * v
        ks.anchor_state[e, 0] = g
        ks.anchor_state[e, 1] = th
        ks.anchor_state[e, 2] = a
    else:
        for q in range(nbw):
            ks.w_row[q] = ks.gamma_coef[e, q] * ks.w_v[q]
        ks.anchor_state[e, 0] = pairwise(ks.w_row, 0, nbw)
        for q in range(nbw):
            ks.w_row[q] = ks.theta_coef[e, q] * ks.w_v[q]
        ks.anchor_state[e, 1] = pairwise(ks.w_row, 0, nbw)
        for q in range(nbw):
            ks.w_row[q] = ks.weight_coef[e, q] * ks.w_v[q]
        ks.anchor_state[e, 2] = pairwise(ks.w_row, 0, nbw)
    ks.edge_anchor[e] = t


@njit(cache=True, inline="always")
def _coef(ks, mode, j, use_fma, a0, a1, a2, a3, a4):  # pragma: no cover - compiled
    """One filter coefficient (``j = variable * nb + basis``): the inputs times
    ``input_map`` in BLAS's order (``imapT`` holds the five factors contiguously)."""
    if use_fma:
        c = fma(a0, ks.imapT[mode, j, 0], 0.0)
        c = fma(a1, ks.imapT[mode, j, 1], c)
        c = fma(a2, ks.imapT[mode, j, 2], c)
        c = fma(a3, ks.imapT[mode, j, 3], c)
        return fma(a4, ks.imapT[mode, j, 4], c)
    c = 0.0 + a0 * ks.imapT[mode, j, 0]
    c = c + a1 * ks.imapT[mode, j, 1]
    c = c + a2 * ks.imapT[mode, j, 2]
    c = c + a3 * ks.imapT[mode, j, 3]
    return c + a4 * ks.imapT[mode, j, 4]


@njit(cache=True, inline="always")
def _coef_row(ks, mode, j, a0, a1, a2, a3, a4):  # pragma: no cover - compiled
    """A coefficient of a batch of one edge as numpy's single-row product (BLAS gemv)
    computes it on this machine (:func:`single_row_probe`)."""
    c = fma(a0, ks.imapT[mode, j, 0], a1 * ks.imapT[mode, j, 1])
    c = fma(a2, ks.imapT[mode, j, 2], c)
    c = fma(a3, ks.imapT[mode, j, 3], c)
    return c + a4 * ks.imapT[mode, j, 4]


@njit(cache=True)
def single_row_probe(inputs, modes, imapT):  # pragma: no cover - compiled
    """:func:`_coef_row` for one-row batches ``inputs[e]`` (compared with numpy once)."""
    E = inputs.shape[0]
    J = imapT.shape[1]
    out = np.empty((E, J))
    for e in range(E):
        a0, a1, a2, a3, a4 = inputs[e, 0], inputs[e, 1], inputs[e, 2], inputs[e, 3], inputs[e, 4]
        for j in range(J):
            m = imapT[modes[e], j]
            c = fma(a0, m[0], a1 * m[1])
            c = fma(a2, m[2], c)
            c = fma(a3, m[3], c)
            out[e, j] = c + a4 * m[4]
    return out


@njit(cache=True)
def _coefs_single(ks, e, mode, a0, a1, a2, a3, a4):  # pragma: no cover - compiled
    """The coefficients of a batch of one edge: numpy's single-row order where found
    (``I_GEMV1``), else through numpy itself (object mode, compiled on first use)."""
    nbw = ks.wlam.size
    if ks.ipar[I_GEMV1] != 0:
        for b in range(nbw):
            ks.gamma_coef[e, b] = _coef_row(ks, mode, b, a0, a1, a2, a3, a4)
            ks.theta_coef[e, b] = _coef_row(ks, mode, nbw + b, a0, a1, a2, a3, a4)
            ks.weight_coef[e, b] = _coef_row(ks, mode, 2 * nbw + b, a0, a1, a2, a3, a4)
        return
    inp = np.array([a0, a1, a2, a3, a4])
    imap = ks.imap2
    with objmode(row="float64[::1]"):
        row = single_row_coefficients(inp, imap)
    off = mode * 3 * nbw
    for b in range(nbw):
        ks.gamma_coef[e, b] = row[off + b]
        ks.theta_coef[e, b] = row[off + nbw + b]
        ks.weight_coef[e, b] = row[off + 2 * nbw + b]


@njit(cache=True)
def edge_coefs(ks, e, single):  # pragma: no cover - compiled
    """``EdgeFilterForms._edge_coefs`` for edge ``e`` (and its anchor-log record, when its
    filter changed).

    ``single``: the Python code computes this edge in a batch of one (numpy's order for a
    single row differs from the batched one).
    """
    cls = (ks.einfo[e] >> 3)
    mode = ks.mode_cls[cls, 1 if ks.active[ks.src[e]] else 0]
    lw = 1 if ks.low[e] else 0
    a0 = ks.anchor_state[e, 0]
    a1 = ks.anchor_state[e, 1]
    a2 = ks.anchor_state[e, 2]
    a3 = ks.inp_cls[cls, lw, 0]
    a4 = ks.inp_cls[cls, lw, 1]
    nbw = ks.wlam.size
    if single:
        _coefs_single(ks, e, mode, a0, a1, a2, a3, a4)
    else:
        uf = ks.ipar[I_FMA_COEF] != 0
        for b in range(nbw):
            ks.gamma_coef[e, b] = _coef(ks, mode, b, uf, a0, a1, a2, a3, a4)
            ks.theta_coef[e, b] = _coef(ks, mode, nbw + b, uf, a0, a1, a2, a3, a4)
            ks.weight_coef[e, b] = _coef(ks, mode, 2 * nbw + b, uf, a0, a1, a2, a3, a4)
    if ks.ipar[I_HISTORY] != 0 and ks.el_key[e] != mode * 2 + lw:
        # a record only where the edge's filter changes (mode or target): a re-anchoring
        # alone restates the same closed form at a later anchor
        ks.el_key[e] = mode * 2 + lw
        k = ks.isc[EL_USED]
        for b in range(nbw):
            ks.el_rows[k, b] = ks.gamma_coef[e, b]
            ks.el_rows[k, nbw + b] = ks.theta_coef[e, b]
            ks.el_rows[k, 2 * nbw + b] = ks.weight_coef[e, b]
        ks.el_item[k] = e
        ks.el_time[k] = ks.edge_anchor[e]
        ks.isc[EL_USED] = k + 1


@njit(cache=True)
def pick_max(ks, row):  # pragma: no cover - compiled
    """``EdgeFilterForms._pick_max``: maximiser of ``a_row,r`` at the anchor (value, then
    derivatives, with the same tolerances)."""
    lo, hi = ks.indptr[row], ks.indptr[row + 1]
    cnt = hi - lo
    nbw = ks.wlam.size
    A = ks.weight_coef
    der = np.empty((cnt, nbw))
    scale = 0.0
    for r in range(cnt):
        for q in range(nbw):
            der[r, q] = A[lo + r, q]
            if abs(der[r, q]) > scale:
                scale = abs(der[r, q])
    scale = pymax(scale, 1e-300)
    lam_max = 1.0
    for q in range(nbw):
        if ks.wlam[q] > lam_max:
            lam_max = ks.wlam[q]
    v0 = np.empty(nbw)
    for q in range(nbw):
        v0[q] = 0.0 ** ks.wpw[q] * math.exp(-ks.wlam[q] * 0.0)
    best = np.arange(cnt)
    nbest = cnt
    vals = np.empty(cnt)
    tmp = np.empty((cnt, nbw))
    for k in range(4):
        top = -math.inf
        for r in range(nbest):
            acc = 0.0
            for q in range(nbw):
                acc = fma(der[best[r], q], v0[q], acc)
            vals[r] = acc
            if acc > top:
                top = acc
        thr = top - 1e-12 * scale * ipow(lam_max, float(k))
        m = 0
        for r in range(nbest):
            if vals[r] >= thr:
                best[m] = best[r]
                m += 1
        nbest = m
        if nbest == 1:
            break
        for r in range(cnt):
            for q in range(nbw):
                acc = 0.0
                for j in range(nbw):
                    acc = fma(der[r, j], ks.wD[q, j], acc)
                tmp[r, q] = acc
        der[:, :] = tmp
    return lo + best[0]


@njit(cache=True, inline="always")
def memo_find(keys, full, key):  # pragma: no cover - compiled
    """``(slot, hit)`` of ``key`` (float64) in a direct-mapped memo: ``keys`` holds each
    slot's key as int64 bits (a hit needs every word equal), ``full`` whether it is set;
    the slot count is a power of two. Each word is folded in with murmur3's 64-bit
    finaliser, so that every bit of the key (signs and exponents too) reaches the slot
    bits."""
    bits = key.view(np.int64)
    h = np.uint64(14695981039346656037)
    for q in range(bits.size):
        h ^= np.uint64(bits[q])
        h ^= h >> np.uint64(33)
        h *= np.uint64(0xFF51AFD7ED558CCD)
        h ^= h >> np.uint64(33)
        h *= np.uint64(0xC4CEB9FE1A85EC53)
        h ^= h >> np.uint64(33)
    slot = int(h & np.uint64(full.size - 1))
    if not full[slot]:
        return slot, False
    for q in range(bits.size):
        if keys[slot, q] != bits[q]:
            return slot, False
    return slot, True


@njit(cache=True, inline="always")
def memo_store(keys, vals, full, slot, key, value):  # pragma: no cover - compiled
    """Set ``slot`` of the memo of :func:`memo_find` to ``key -> value`` (evicting)."""
    bits = key.view(np.int64)
    for q in range(bits.size):
        keys[slot, q] = bits[q]
    vals[slot] = value
    full[slot] = True


@njit(cache=True)
def memo_probe(keys, vals, full, key, value):  # pragma: no cover - compiled
    """Look ``key`` up; on a miss store ``value``. Returns ``(slot, hit, value held)``
    (tests of the memo on small tables)."""
    slot, hit = memo_find(keys, full, key)
    if not hit:
        memo_store(keys, vals, full, slot, key, value)
    return slot, hit, vals[slot]


@njit(cache=True)
def kink_time(ks, chosen, row, s_hi):  # pragma: no cover - compiled
    """``EdgeFilterForms._kink``: first time after the anchor where a candidate of ``row``
    overtakes ``chosen`` (``inf`` if none); the root isolation is the Python one."""
    ks.stats[S_KSEARCH] += 1
    A = ks.weight_coef
    nbw = ks.wlam.size
    scale = 0.0
    for q in range(nbw):
        if abs(A[chosen, q]) > scale:
            scale = abs(A[chosen, q])
    first = math.inf
    d = np.empty(nbw)
    neg_terms = np.empty(nbw)
    wl = ks.wlam
    wp = ks.wpw
    for r in range(ks.indptr[row], ks.indptr[row + 1]):
        if r == chosen:
            continue
        dmax = 0.0
        for q in range(nbw):
            d[q] = A[chosen, q] - A[r, q]
            if abs(d[q]) > dmax:
                dmax = abs(d[q])
        if dmax <= 1e-14 * scale:
            continue
        c0 = 0.0
        for q in range(nbw):
            c0 = fma(d[q], ks.a_const[q], c0)
        for q in range(nbw):
            neg_terms[q] = pymin(d[q] * ks.a_peak_pos[q], 0.0)
        neg = pairwise(neg_terms, 0, nbw)
        if c0 + neg > 0.0 or (neg == 0.0 and c0 >= 0.0):
            continue
        # first_overtake is a pure function of (d, s_hi), and a hub's candidates repeat
        # the same coefficient differences (edges in one mode re-anchored together): a
        # memo keyed on the bits enters object mode once per distinct key
        key = ks.w_okey
        for q in range(nbw):
            key[q] = d[q]
        key[nbw] = s_hi
        slot, hit = memo_find(ks.ot_keys, ks.ot_full, key)
        if hit:
            rt = ks.ot_vals[slot]
        else:
            with objmode(rt="float64"):
                rt = first_overtake(d, wl, wp, s_hi)
            memo_store(ks.ot_keys, ks.ot_vals, ks.ot_full, slot, key, rt)
        first = pymin(first, rt)
    return first


# --------------------------------------------------------------------------- command and effort
@njit(cache=True)
def command_coef(ks, t0, C):  # pragma: no cover - compiled
    """``CommandExpansion.coef``: ``C`` (filled) with ``c = C . basis(t - t0)``; returns ``t_end``."""
    fp = ks.fpar
    if ks.ipar[I_CMD_CONST] != 0:
        C[0] = fp[F_LEVEL]
        return math.inf
    half = fp[F_HALF]
    tau = fp[F_TAU]
    mu = fp[F_MU]
    # command.half_period_index: floor(t0 / half), corrected against the products k half
    k = math.floor(t0 / half)
    if (k + 1) * half <= t0:
        k += 1
    elif k * half > t0:
        k -= 1
    k = max(k, 0)
    tab = ks.cmd_tab
    s = tab[k, 0]
    zk0, zk1, zk2 = tab[k, 1], tab[k, 2], tab[k, 3]
    r = (t0 - k * half) / tau
    e = math.exp(-r)
    z0 = zk0 * e
    z1 = (zk1 + zk0 * r) * e
    z2 = (zk2 + zk1 * r + zk0 * r * r / 2) * e
    idx = ks.cmd_idx
    C[idx[0]] = s
    C[idx[1]] = z2
    C[idx[2]] = z1 * mu
    C[idx[3]] = z0 * mu * mu / 2
    return (k + 1) * half


@njit(cache=True)
def basis_integral(ks, key, S):  # pragma: no cover - compiled
    lam = ks.elam[key]
    p = ks.epw[key]
    if lam > 0.0:
        x = lam * S
        return ks.efact[key] * reg_gamma(p, x, math.exp(-x))
    return S ** float(p + 1) / (p + 1.0)


@njit(cache=True)
def add_effort(ks, i, S):  # pragma: no cover - compiled
    """``int_0^S u_i^2`` of node ``i``'s current closed form, added to the effort.

    ``sum_ab V_a V_b G_ab(S)`` over the non-zero coefficients (``G`` symmetric), each
    product-basis integral once and one exponential per rate.
    """
    nb = ks.ulam.size
    nz = 0
    for a in range(nb):
        if ks.u_coef[i, a] != 0.0:
            ks.w_nz[nz] = a
            nz += 1
    if nz == 0:
        return
    ks.isc[STAMP] += 1
    stamp = ks.isc[STAMP]
    row = 0.0
    for ia in range(nz):
        a = ks.w_nz[ia]
        inner = 0.0
        for ib in range(ia, nz):
            b = ks.w_nz[ib]
            key = ks.pair_key[a, b]
            if ks.w_istamp[key] != stamp:
                ks.w_istamp[key] = stamp
                lam = ks.elam[key]
                p = ks.epw[key]
                if lam > 0.0:
                    x = lam * S
                    g = ks.egrp[key]
                    if ks.w_gstamp[g] != stamp:
                        ks.w_gstamp[g] = stamp
                        ks.w_gval[g] = math.exp(-x)
                    ks.w_ival[key] = ks.efact[key] * reg_gamma(p, x, ks.w_gval[g])
                else:
                    ks.w_ival[key] = S ** float(p + 1) / (p + 1.0)
            term = ks.w_ival[key] * ks.u_coef[i, b]
            inner += term if ib == ia else 2.0 * term
        row += ks.u_coef[i, a] * inner
    # compensated total (Neumaier): a run adds ~10^7 rows
    tot = ks.fsc[X_EFFORT]
    y = tot + row
    if abs(tot) >= abs(row):
        ks.fsc[X_EFFORT_C] += (tot - y) + row
    else:
        ks.fsc[X_EFFORT_C] += (row - y) + tot
    ks.fsc[X_EFFORT] = y


# --------------------------------------------------------------------------- re-anchoring
@njit(cache=True)
def x_of(ks, nodes, nn, t, out):  # pragma: no cover - compiled
    """``ClosedFormMachine.x_at``: scalar term loop up to 32 nodes, else numpy (x_dense)."""
    if nn <= SCALAR_X_MAX:
        for q in range(nn):
            i = nodes[q]
            x, _ = node_eval(ks, i, t - ks.node_anchor[i])
            ks.stats[S_CFE] += 1
            out[q] = x + ks.xs_built[i]
        return
    sel = nodes[:nn].copy()
    xa, na, uc, ul, up = ks.x_anchor, ks.node_anchor, ks.u_coef, ks.ulam, ks.upw
    with objmode(res="float64[::1]"):
        res = dense_x(sel, t, xa, na, uc, ul, up)
    out[:nn] = res


@njit(cache=True, inline="always")
def _eff_edge(ks, e):  # pragma: no cover - compiled
    """Effective weight's edge of ``e`` (Remarks 3/4): itself, its reverse, or the chosen
    maximiser (``maxpick``, set by :func:`recompute`)."""
    ro = (ks.einfo[e] & 3)
    if ro == 0:
        return e
    if ro == 1:
        return ks.rev[e]
    return ks.maxpick[e]


@njit(cache=True)
def recompute(ks, nodes, nn, t):  # pragma: no cover - compiled
    """``ClosedFormMachine.recompute``: re-anchor ``nodes[:nn]`` (ascending) at ``t`` and
    re-predict their crossings. Returns 0 or 1 (a stalled crossing search)."""
    if nn == 0:
        return 0
    predict_on = ks.ipar[I_PREDICT] != 0
    prof = ks.ipar[I_PROFILE] != 0
    ks.stats[S_RECOMP] += nn
    nb = ks.ulam.size
    nbw = ks.wlam.size
    nbc = ks.w_c.size
    horizon = ks.fpar[F_HORIZON]
    c0 = cycles() if prof else 0
    x_of(ks, nodes, nn, t, ks.f_xnew)
    if prof:
        ks.prof[P_XEVAL] += cycles() - c0
    if predict_on and ks.ipar[I_INTEGRALS] != 0:
        c0 = cycles() if prof else 0
        for q in range(nn):
            i = nodes[q]
            add_effort(ks, i, t - ks.node_anchor[i])
        if prof:
            ks.prof[P_EFFORT] += cycles() - c0
    for q in range(nn):
        i = nodes[q]
        ks.node_anchor[i] = t
        ks.x_anchor[i] = ks.f_xnew[q]
    # weights read by these nodes (own, mirrored, the rows a max reads), re-anchored at t
    c0 = cycles() if prof else 0
    ks.isc[STAMP] += 1
    stamp = ks.isc[STAMP]
    nes = 0
    nx = 0
    # the reads of algebraic weights first (mirrored edges, the rows a max reads): only
    # they can repeat, or be an own edge of another node of the set
    if ks.ipar[I_ANY_ALG] != 0:
        for q in range(nn):
            i = nodes[q]
            for e in range(ks.indptr[i], ks.indptr[i + 1]):
                ro = ks.einfo[e] & 3
                if ro == 0:
                    continue
                if ro == 2:
                    j = ks.dst[e]
                    lo, hi = ks.indptr[j], ks.indptr[j + 1]
                else:
                    lo = ks.rev[e]
                    hi = lo + 1
                for r in range(lo, hi):
                    if not set_has(ks.buf_read, nx, r, ks.mark_e, stamp):
                        nx = set_add(ks.buf_read, nx, r, ks.mark_e, stamp)
                        if ((ks.einfo[r] >> 2) & 1) and ks.edge_anchor[r] != t:
                            ks.buf_es[nes] = r
                            nes += 1
    # then the own edges (distinct: each lies in one row) not read above
    for q in range(nn):
        i = nodes[q]
        for e in range(ks.indptr[i], ks.indptr[i + 1]):
            if (ks.einfo[e] & 3) == 0 and (nx == 0 or not set_has(ks.buf_read, nx, e, ks.mark_e, stamp)):
                if ((ks.einfo[e] >> 2) & 1) and ks.edge_anchor[e] != t:
                    ks.buf_es[nes] = e
                    nes += 1
    edge_states(ks, ks.buf_es, nes, t)
    for q in range(nes):
        edge_coefs(ks, ks.buf_es[q], nes == 1)
    if prof:
        ks.prof[P_ESTATE] += cycles() - c0
    # coefficients of u (control_signal: u_i = sum_e a_e (w_e + k_i c)), Remark 4 kinks
    t_end = math.inf
    have_cmd = False
    nlead = 0
    for q in range(nn):
        if ks.is_leader[nodes[q]]:
            nlead += 1
    seq_products = nlead == 1 and ks.ipar[I_PROD_SEQ] != 0
    # otherwise numpy's own product over all leader rows at once (as the Python code)
    lead_rows = np.empty((nlead, nbw * nbc)) if (nlead > 0 and not seq_products) else ks.pm
    lead_pos = np.empty(nlead, dtype=np.int64) if (nlead > 0 and not seq_products) else ks.one
    nl = 0
    # a row that several max edges read (the leaves of one hub) is decided once: the
    # maximiser and the kink depend on the row and t only
    ks.isc[STAMP] += 1
    mstamp = ks.isc[STAMP]
    for q in range(nn):
        i = nodes[q]
        ks.f_kink[q] = math.inf
        lo, hi = ks.indptr[i], ks.indptr[i + 1]
        cnt = hi - lo
        xs_i = ks.xs[i]
        k_i = ks.kf[i]
        for e in range(lo, hi):
            if (ks.einfo[e] & 3) == 2:
                row = ks.dst[e]
                if ks.mx_mark[row] != mstamp:
                    f = pick_max(ks, row)
                    kink = math.inf
                    if predict_on:
                        s_hi = pymin(ks.fpar[F_KINK_WINDOW] / ks.fpar[F_LAM_MIN], horizon - t)
                        kink = kink_time(ks, f, row, s_hi) if s_hi > 0 else math.inf
                    ks.mx_mark[row] = mstamp
                    ks.mx_pick[row] = f
                    ks.mx_kink[row] = kink
                f = ks.mx_pick[row]
                ks.maxpick[e] = f
                if predict_on:
                    ks.f_kink[q] = ks.mx_kink[row]
        for b in range(nb):
            ks.u_coef[i, b] = 0.0
        # np.add.reduceat over the row of A[eff_e, b] * w_e (w_e = edge_offsets): the
        # first term plus numpy's pairwise sum of the rest, sequential below 8 terms
        if cnt <= 8:
            for r in range(cnt):
                e = lo + r
                f = _eff_edge(ks, e)
                w = -((xs_i - ks.xs[ks.dst[e]]) + k_i * xs_i)
                for b in range(nbw):
                    term = ks.weight_coef[f, b] * w
                    if r == 0:
                        ks.w_v[b] = term
                        ks.w_row[b] = -0.0
                    else:
                        ks.w_row[b] += term
            for b in range(nbw):
                ks.u_coef[i, ks.weight_in_u[b]] = ks.w_v[b] + ks.w_row[b] if cnt > 1 else ks.w_v[b]
        else:
            for b in range(nbw):
                for r in range(cnt):
                    e = lo + r
                    w = -((xs_i - ks.xs[ks.dst[e]]) + k_i * xs_i)
                    ks.w_pw[r] = ks.weight_coef[_eff_edge(ks, e), b] * w
                ks.u_coef[i, ks.weight_in_u[b]] = reduceat_sum(ks.w_pw, cnt)
        if ks.is_leader[i]:
            if not have_cmd:
                t_end = command_coef(ks, t, ks.w_c)
                have_cmd = True
            for b in range(nbw):
                for r in range(cnt):
                    ks.w_pw[r] = ks.weight_coef[_eff_edge(ks, lo + r), b]
                da = reduceat_sum(ks.w_pw, cnt)
                for c in range(nbc):
                    ks.w_kout[b * nbc + c] = k_i * (da * ks.w_c[c])
            if seq_products:  # kout @ product_map: BLAS's sum over the rows, in order
                for u in range(nb):
                    ks.w_v[u] = 0.0
                for r in range(nbw * nbc):
                    u = ks.prod_u[r]
                    ks.w_v[u] = ks.w_v[u] + ks.w_kout[r]
                for u in range(nb):
                    ks.u_coef[i, u] = ks.u_coef[i, u] + ks.w_v[u]
            else:
                for r in range(nbw * nbc):
                    lead_rows[nl, r] = ks.w_kout[r]
                lead_pos[nl] = q
                nl += 1
            ks.f_send[q] = pymin(horizon, t_end)
        else:
            ks.f_send[q] = horizon
    if nl > 0:
        pmat = ks.pm
        with objmode(prod="float64[:, ::1]"):
            prod = product_rows(lead_rows, pmat)
        for r in range(nl):
            i = nodes[lead_pos[r]]
            for u in range(nb):
                ks.u_coef[i, u] = ks.u_coef[i, u] + prod[r, u]
    # anchor log, validity, versions, kept terms
    log = ks.ipar[I_HISTORY] != 0
    k = ks.isc[NL_USED]
    for q in range(nn):
        i = nodes[q]
        if log:
            ks.nl_item[k] = i
            ks.nl_time[k] = t
            ks.nl_rows[k, 0] = ks.f_xnew[q]
            for b in range(nb):
                ks.nl_rows[k, 1 + b] = ks.u_coef[i, b]
            k += 1
        ks.valid_until[i] = ks.f_send[q]
        ks.version[i] += 1
        ks.search_steps[i] = 0
        ks.e0[i] = ks.x_anchor[i] - ks.xs[i]
        ks.xs_built[i] = ks.xs[i]
    ks.isc[NL_USED] = k
    if not predict_on:
        return 0
    for q in range(nn):
        i = nodes[q]
        end = ks.f_send[q]
        if ks.ipar[I_ANY_ALG] != 0 and math.isfinite(ks.f_kink[q]):
            tk = t + ks.f_kink[q]
            if tk < end:
                heap_push(ks, tk, KINK, i, ks.version[i])
                end = tk
        ks.valid_until[i] = end
        if predict(ks, i, t) != 0:
            return 1
    return 0


@njit(cache=True)
def jump(ks, nodes, nn, t, have_values, values, xv, slopes):  # pragma: no cover - compiled
    """``ClosedFormMachine.jump`` of ``nodes[:nn]`` (ascending) at ``t``: ``xv``/``slopes``
    are filled. Returns 0 or 1 (a stalled crossing search)."""
    predict_on = ks.ipar[I_PREDICT] != 0
    prof = ks.ipar[I_PROFILE] != 0
    if have_values:
        for q in range(nn):
            xv[q] = values[q]
            slopes[q] = 0.0
    elif predict_on and nn <= SCALAR_X_MAX:
        # x_at and the slopes: the same closed form at the same point, evaluated once
        for q in range(nn):
            i = nodes[q]
            e, u = node_eval(ks, i, t - ks.node_anchor[i])
            ks.stats[S_CFE] += 2
            xv[q] = e + ks.xs_built[i]
            slopes[q] = u
    else:
        x_of(ks, nodes, nn, t, xv)
        for q in range(nn):
            slopes[q] = 0.0
            if predict_on:
                i = nodes[q]
                _, u = node_eval(ks, i, t - ks.node_anchor[i])
                ks.stats[S_CFE] += 1
                slopes[q] = u
    # rows the jump map can change, and their moving edges
    ks.isc[STAMP] += 1
    nR = broadcast_rows(ks.indptr, ks.dst, nodes, nn, ks.mark_a, ks.isc[STAMP], ks.buf_r)
    nE = 0
    for q in range(nR):
        r = ks.buf_r[q]
        for e in range(ks.indptr[r], ks.indptr[r + 1]):
            if (ks.einfo[e] >> 2) & 1:
                ks.buf_er[nE] = e
                nE += 1
    # states at t with the old targets; the coefficients follow the new ones below
    c0 = cycles() if prof else 0
    nes = 0
    for q in range(nE):
        e = ks.buf_er[q]
        if ks.edge_anchor[e] != t:
            ks.buf_es[nes] = e
            nes += 1
    edge_states(ks, ks.buf_es, nes, t)
    if prof:
        ks.prof[P_ESTATE] += cycles() - c0
    for q in range(nR):
        ks.act_old[q] = ks.active[ks.buf_r[q]]
    for q in range(nE):
        ks.low_old[q] = ks.low[ks.buf_er[q]]
    c0 = cycles() if prof else 0
    ks.isc[STAMP] += 1
    bstamp = ks.isc[STAMP]
    for q in range(nn):
        ks.xs[nodes[q]] = xv[q]
        if nn > SMALL_SET:
            ks.mark_b[nodes[q]] = bstamp
    update_rows(
        ks.indptr,
        ks.dst,
        ks.xs,
        ks.phi,
        ks.excluded,
        ks.recording,
        ks.active,
        ks.low,
        ks.buf_r,
        nR,
        nodes,
        nn,
        ks.mark_b,
        bstamp,
        ks.fpar[F_DTHR],
        ks.fpar[F_ETHR],
        ks.ipar[I_HAS_EPS] != 0,
        ks.ipar[I_EXCLUSION] != 0,
    )
    if prof:
        ks.prof[P_JMAP] += cycles() - c0
    # rows whose targets changed
    ks.isc[STAMP] += 1
    cst = ks.isc[STAMP]
    nc = 0
    for q in range(nR):
        r = ks.buf_r[q]
        if ks.active[r] != ks.act_old[q] and not set_has(ks.buf_chg, nc, r, ks.mark_b, cst):
            nc = set_add(ks.buf_chg, nc, r, ks.mark_b, cst)
    for q in range(nE):
        e = ks.buf_er[q]
        if ks.low[e] != ks.low_old[q]:
            r = ks.src[e]
            if not set_has(ks.buf_chg, nc, r, ks.mark_b, cst):
                nc = set_add(ks.buf_chg, nc, r, ks.mark_b, cst)
    c0 = cycles() if prof else 0
    for q in range(nE):
        edge_coefs(ks, ks.buf_er[q], nE == 1)
    if prof:
        ks.prof[P_ECOEF] += cycles() - c0
    na = 0
    if ks.ipar[I_ANY_ALG] != 0 and nc > 0:
        ks.isc[STAMP] += 1
        ast = ks.isc[STAMP]
        for q in range(nR):
            na = set_add(ks.buf_aff, na, ks.buf_r[q], ks.mark_a, ast)
        for q in range(nc):
            r = ks.buf_chg[q]
            for p in range(ks.dep_ptr[r], ks.dep_ptr[r + 1]):
                j = ks.dep_nodes[p]
                if not set_has(ks.buf_aff, na, j, ks.mark_a, ast):
                    na = set_add(ks.buf_aff, na, j, ks.mark_a, ast)
        ks.buf_aff[:na].sort()
    else:
        for q in range(nR):
            ks.buf_aff[q] = ks.buf_r[q]
        na = nR
    return recompute(ks, ks.buf_aff, na, t)


# --------------------------------------------------------------------------- entry points
@njit(cache=True)
def k_recompute(state, nodes, t):  # pragma: no cover - compiled
    """Entry point: ``recompute(nodes, t)`` (``nodes`` ascending)."""
    return recompute(view_of(state), nodes, nodes.size, t)


@njit(cache=True)
def k_jump(state, nodes, t, have_values, values, xv, slopes):  # pragma: no cover - compiled
    """Entry point: ``jump(nodes, t, values)``."""
    return jump(view_of(state), nodes, nodes.size, t, have_values, values, xv, slopes)


@njit(cache=True)
def k_eval_nodes(state, nodes, t, x, u):  # pragma: no cover - compiled
    """``(x_i(t), u_i(t))`` of ``nodes`` from the current term masks (no counters)."""
    ks = view_of(state)
    for q in range(nodes.size):
        i = nodes[q]
        e, v = node_eval(ks, i, t - ks.node_anchor[i])
        x[q] = e + ks.xs_built[i]
        u[q] = v


@njit(cache=True)
def anchor_eval_probe(state, i):  # pragma: no cover - compiled
    """``node_eval(i, 0.0)`` and ``node_eval_at_anchor(i)`` (tests compare the bits)."""
    ks = view_of(state)
    e1, v1 = node_eval(ks, i, 0.0)
    e2, v2 = node_eval_at_anchor(ks, i)
    return e1, v1, e2, v2


@njit(cache=True)
def k_edge_coefs_all(state):  # pragma: no cover - compiled
    """The initial filter coefficients of every edge (``EdgeFilterForms._edge_coefs`` of
    all edges; logged with the history)."""
    ks = view_of(state)
    m = ks.edge_anchor.size
    for e in range(m):
        edge_coefs(ks, e, m == 1)


@njit(cache=True)
def k_set_log_buffers(state, nl_item, nl_time, nl_rows, el_item, el_time, el_rows):  # pragma: no cover
    """Give the kernels fresh anchor-log buffers (the filled ones go to the logs as they are)."""
    state.nl_item = unowned(nl_item)
    state.nl_time = unowned(nl_time)
    state.nl_rows = unowned(nl_rows)
    state.el_item = unowned(el_item)
    state.el_time = unowned(el_time)
    state.el_rows = unowned(el_rows)


@njit(cache=True)
def k_cycles():  # pragma: no cover - compiled
    """The time-stamp counter (to convert the profile's cycle counts to seconds)."""
    return cycles()


@njit(cache=True)
def k_close_effort(state, t):  # pragma: no cover - compiled
    """Close every node's open interval at ``t`` in the effort integral."""
    ks = view_of(state)
    for i in range(ks.node_anchor.size):
        add_effort(ks, i, t - ks.node_anchor[i])


@njit(cache=True)
def _record_jump(ks, t, jump_index, nodes, nn, xv, slopes):  # pragma: no cover - compiled
    k = ks.isc[N_EV]
    for q in range(nn):
        ks.ev_t[k] = t
        ks.ev_i[k] = nodes[q]
        ks.ev_j[k] = jump_index + 1
        ks.ev_s[k] = slopes[q]
        ks.ev_x[k] = xv[q]
        k += 1
    ks.isc[N_EV] = k
    ks.isc[N_EV_TOTAL] += nn


@njit(cache=True)
def _record_op(ks, t, kind, arg):  # pragma: no cover - compiled
    k = ks.isc[N_OPS]
    ks.ops[k, 0] = t
    ks.ops[k, 1] = kind
    ks.ops[k, 2] = arg
    ks.isc[N_OPS] = k + 1


@njit(cache=True, inline="always")
def _prefetch_around(ks, i):  # pragma: no cover - compiled
    """Node ``i``'s record and row, and the first line of each of its edge records."""
    lo = ks.indptr[i]
    prefetch(ks.node_anchor, i)
    prefetch(ks.u_coef, i)
    prefetch(ks.xs, i)
    prefetch(ks.version, i)
    prefetch(ks.indptr, i)
    prefetch(ks.dst, lo)
    prefetch(ks.einfo, lo)
    prefetch(ks.rev, lo)
    for e in range(lo, ks.indptr[i + 1]):
        prefetch(ks.edge_anchor, e)
        prefetch(ks.weight_coef, e)


@njit(cache=True)
def prefetch_node(ks, i):  # pragma: no cover - compiled
    """Prefetch what a jump of node ``i`` reads first: its record, its neighbours' records
    and the first line of every edge record around them (a hint: no value changes).
    Issued for the queue's next event while the current one is computed, it hides part
    of the memory latency of large networks (about 6 % per event at n = 10^5)."""
    _prefetch_around(ks, i)
    for e in range(ks.indptr[i], ks.indptr[i + 1]):
        _prefetch_around(ks, ks.dst[e])


@njit(cache=True)
def run_events(state, max_jumps):  # pragma: no cover - compiled
    """The driver loop of :func:`hybrid_oc.engines.exact.simulate_exact`, compiled.

    Runs until the horizon (``RUN_DONE``), the event budget or the accumulation test
    (``RUN_BUDGET``/``RUN_ZENO``, after the jump that trips it), a stalled search
    (``RUN_ERROR``), an output buffer that may not hold one more operation
    (``RUN_DRAIN``); after every ``max_jumps``-th jump of the run (if > 0) it tests the
    projected event budget (``RUN_PROJECTED``) and, with a progress callback, returns
    (``RUN_BATCH``).
    Re-entrant: every piece of state lives in ``state``.
    """
    ks = view_of(state)
    fp, ip, isc, fsc = ks.fpar, ks.ipar, ks.isc, ks.fsc
    prof = ip[I_PROFILE] != 0
    c_loop = cycles() if prof else 0
    T = fp[F_HORIZON]
    tie = fp[F_TIE]
    n = ks.node_anchor.size
    m = ks.edge_anchor.size
    history = ip[I_HISTORY] != 0
    nsw = ip[I_NSW]
    zj = ip[I_ZENO_JUMPS]
    status = RUN_DONE
    while True:
        # a safe point: room for one more operation of any size?
        if (
            isc[N_EV] + n > ks.ev_t.size
            or isc[N_OPS] + 1 > ks.ops.shape[0]
            or (history and (isc[NL_USED] + n > ks.nl_item.size or isc[EL_USED] + 2 * m > ks.el_item.size))
        ):
            status = RUN_DRAIN
            break
        if max_jumps > 0 and isc[N_JUMPS] % max_jumps == 0 and isc[N_JUMPS] != isc[LAST_BATCH]:
            isc[LAST_BATCH] = isc[N_JUMPS]  # after every max_jumps-th jump of the run
            # the projected event budget (engines/_budget.py): its mean-rate condition, the
            # same expression; Python checks the recent rate and resumes the loop or stops
            ne = isc[N_EV_TOTAL]
            tt = fsc[X_T]
            if ne >= ip[I_MIN_PROJ] and tt > 0 and ne * T / tt > fp[F_PROJ_LIMIT]:
                status = RUN_PROJECTED
                break
            if ip[I_PROGRESS] != 0:
                isc[LAST_STEPS] = isc[N_STEPS]
                status = RUN_BATCH
                break
        # however few the jumps, back to the progress callback now and then
        if ip[I_PROGRESS] != 0 and isc[N_STEPS] - isc[LAST_STEPS] >= STEPS_PER_BATCH:
            isc[LAST_STEPS] = isc[N_STEPS]
            status = RUN_BATCH
            break
        isc[N_STEPS] += 1
        c0 = cycles() if prof else 0
        t_sw = ks.switches[isc[K_SW]] if isc[K_SW] < nsw else T
        heap_drop_stale_head(ks)
        if isc[H_SIZE] > isc[H_COMPACT_AT]:
            heap_compact(ks)
            ks.stats[S_COMPACT] += 1
            # the next one after at least the base slack of pushes, however many entries
            # stay valid (a node may hold a prediction and a kink): amortised O(1)
            isc[H_COMPACT_AT] = pymax(ip[I_COMPACT_AT], isc[H_SIZE] + ip[I_COMPACT_AT] - n)
        if prof:
            ks.prof[P_QUEUE] += cycles() - c0
        if isc[H_SIZE] == 0 or ks.h_f[0, 0] >= t_sw:
            if t_sw >= T:
                status = RUN_DONE
                break
            t = t_sw
            fsc[X_T] = t
            c1 = cycles() if prof else 0
            p0 = ks.prof[P_PRED]
            err = recompute(ks, ks.leaders, ks.leaders.size, t)
            if prof:
                ks.prof[P_UPDATE] += cycles() - c1
                ks.prof[P_PRED_IN_UPDATE] += ks.prof[P_PRED] - p0
            if err != 0:
                status = RUN_ERROR
                break
            _record_op(ks, t, 2, -1)
            ks.stats[S_SWITCHES] += 1
            isc[K_SW] += 1
            continue
        c0 = cycles() if prof else 0
        t_e, kind, i, _ = heap_pop(ks)
        if prof:
            ks.prof[P_QUEUE] += cycles() - c0
        if kind == CHECK:
            if predict(ks, i, t_e) != 0:
                status = RUN_ERROR
                break
            continue
        if kind == KINK:
            t = t_e
            fsc[X_T] = t
            ks.one[0] = i
            c1 = cycles() if prof else 0
            p0 = ks.prof[P_PRED]
            err = recompute(ks, ks.one, 1, t)
            if prof:
                ks.prof[P_UPDATE] += cycles() - c1
                ks.prof[P_PRED_IN_UPDATE] += ks.prof[P_PRED] - p0
            if err != 0:
                status = RUN_ERROR
                break
            _record_op(ks, t, 1, i)
            ks.stats[S_KINKS] += 1
            continue
        # a crossing: gather the tie window
        t = t_e
        fsc[X_T] = t
        isc[STAMP] += 1
        nst = isc[STAMP]
        nn = set_add(ks.buf_nodes, 0, i, ks.mark_c, nst)
        nd = 0
        err = 0
        while isc[H_SIZE] > 0 and ks.h_f[0, 0] <= t + tie:
            c0 = cycles() if prof else 0
            te2, kind2, i2, v2 = heap_pop(ks)
            if prof:
                ks.prof[P_QUEUE] += cycles() - c0
            if v2 != ks.version[i2]:
                continue
            if kind2 == CROSS:
                if not set_has(ks.buf_nodes, nn, i2, ks.mark_c, nst):
                    nn = set_add(ks.buf_nodes, nn, i2, ks.mark_c, nst)
            elif kind2 == CHECK:
                if predict(ks, i2, te2) != 0:
                    err = 1
                    break
            else:
                ks.buf_def_t[nd] = te2
                ks.buf_def_k[nd] = kind2
                ks.buf_def_i[nd] = i2
                ks.buf_def_v[nd] = v2
                nd += 1
        if err != 0:
            status = RUN_ERROR
            break
        ks.buf_nodes[:nn].sort()
        if isc[H_SIZE] > 0:  # the next event's records, fetched while this one is computed
            prefetch_node(ks, ks.h_i[0, 2] // _NODE_SHIFT)
        jump_index = isc[N_JUMPS]
        c1 = cycles() if prof else 0
        p0 = ks.prof[P_PRED]
        err = jump(ks, ks.buf_nodes, nn, t, False, ks.f_xv, ks.f_xv, ks.f_sl)
        if prof:
            ks.prof[P_UPDATE] += cycles() - c1
            ks.prof[P_PRED_IN_UPDATE] += ks.prof[P_PRED] - p0
        if err != 0:
            status = RUN_ERROR
            break
        for q in range(nd):
            i2 = ks.buf_def_i[q]
            if ks.buf_def_v[q] == ks.version[i2]:
                heap_push(ks, pymax(ks.buf_def_t[q], t), ks.buf_def_k[q], i2, ks.version[i2])
        _record_op(ks, t, 0, jump_index)
        ks.jt_ring[jump_index % zj] = t
        isc[N_JUMPS] = jump_index + 1
        _record_jump(ks, t, jump_index, ks.buf_nodes, nn, ks.f_xv, ks.f_sl)
        # budget_exceeded (engines/_budget.py), after each jump
        if isc[N_EV_TOTAL] >= ip[I_MAX_EVENTS]:
            status = RUN_BUDGET
            break
        nj = isc[N_JUMPS]
        if nj >= zj and t - ks.jt_ring[(nj - zj) % zj] < fp[F_ZENO_WINDOW]:
            status = RUN_ZENO
            break
    if prof:
        ks.prof[P_LOOP] += cycles() - c_loop
    return status


# --------------------------------------------------------------------------- post-processing
@njit(cache=True)
def _integral(lam, p, fact, S):  # pragma: no cover - compiled
    """``int_0^S r^p e^{-lam r} dr`` (``fact = p! / lam^(p+1)``)."""
    if lam > 0.0:
        x = lam * S
        return fact * reg_gamma(p, x, math.exp(-x))
    return S ** float(p + 1) / (p + 1.0)


@njit(cache=True)
def basis_integral_sums(S, piece, base1, W1, lam1, pw1, fact1, base2, W2, lam2, pw2, fact2):  # pragma: no cover
    """``base1[k] + sum_q W1[k, q] int_0^S b1_q`` and the same with the second basis, at
    every point (``k = piece[i]``): the cumulative integrals of the command and of its
    square (``CommandExpansion.cumulative``)."""
    n = S.size
    out1 = np.empty(n)
    out2 = np.empty(n)
    for i in range(n):
        kk = piece[i]
        s = S[i]
        acc = 0.0
        for q in range(lam1.size):
            acc += W1[kk, q] * _integral(lam1[q], pw1[q], fact1[q], s)
        out1[i] = base1[kk] + acc
        acc = 0.0
        for q in range(lam2.size):
            acc += W2[kk, q] * _integral(lam2[q], pw2[q], fact2[q], s)
        out2[i] = base2[kk] + acc
    return out1, out2


@njit(cache=True)
def squared_error_sums(t, i, xv, c1, c2, x0, c1_0, c2_0, c1_T, c2_T, T):  # pragma: no cover
    """``int_0^T (xs_j - c)^2 dt`` per node ``j`` for a piecewise constant ``xs`` (one pass).

    Events ``(t[k], i[k], xv[k])``, each node's in time order; ``c1``/``c2`` the command's
    cumulative integrals ``int_0^t c`` and ``int_0^t c^2`` at the event times, ``c1_0`` ...
    ``c2_T`` at 0 and ``T``. Node ``j`` holds ``x0[j]`` up to its first event and each
    event's value up to its next one (or ``T``); a segment ``[a, b)`` with value ``v``
    contributes ``v^2 (b - a) - 2 v (C1(b) - C1(a)) + (C2(b) - C2(a))``, added per node in
    time order, the last segment at the end.
    """
    n = x0.size
    out = np.zeros(n)
    last_t = np.zeros(n)
    last_v = x0.copy()
    last_c1 = np.full(n, c1_0)
    last_c2 = np.full(n, c2_0)
    for k in range(t.size):
        j = i[k]
        v = last_v[j]
        out[j] += v * v * (t[k] - last_t[j]) - 2 * v * (c1[k] - last_c1[j]) + (c2[k] - last_c2[j])
        last_t[j] = t[k]
        last_v[j] = xv[k]
        last_c1[j] = c1[k]
        last_c2[j] = c2[k]
    for j in range(n):
        v = last_v[j]
        out[j] += v * v * (T - last_t[j]) - 2 * v * (c1_T - last_c1[j]) + (c2_T - last_c2[j])
    return out


# --------------------------------------------------------------------------- probes
@njit(cache=True)
def coefficient_probe(inputs, modes, imap, use_fma):  # pragma: no cover - compiled
    """The kernels' filter coefficients ``(E, 3, nb)`` for ``inputs`` (E, 5) and ``modes``:
    compared once with :meth:`FilterClosedForm.coefficients` to pick the BLAS order."""
    E = inputs.shape[0]
    nbw = imap.shape[3]
    out = np.empty((E, 3, nbw))
    for e in range(E):
        mode = modes[e]
        for v in range(3):
            for b in range(nbw):
                if use_fma:
                    c = 0.0
                    for k in range(5):
                        c = fma(inputs[e, k], imap[k, mode, v, b], c)
                else:
                    c = 0.0
                    for k in range(5):
                        c = c + inputs[e, k] * imap[k, mode, v, b]
                out[e, v, b] = c
    return out


@njit(cache=True)
def basis_values_probe(s, lam, pw, vmath, fe, fp):  # pragma: no cover - compiled
    """The kernels' ``Basis.values(s)`` (vector math of numpy if ``vmath``, else libm)."""
    out = np.empty((s.size, lam.size))
    for i in range(s.size):
        for q in range(lam.size):
            if vmath:
                out[i, q] = vcall2(fp, s[i], pw[q]) * vcall1(fe, -lam[q] * s[i])
            else:
                out[i, q] = s[i] ** pw[q] * math.exp(-lam[q] * s[i])
    return out


@njit(cache=True)
def product_probe(kout, prod_u, nb, seq):  # pragma: no cover - compiled
    """The kernels' ``kout @ product_map`` for one leader row (see :func:`coefficient_probe`)."""
    P = np.zeros(nb)
    for r in range(kout.size):
        u = prod_u[r]
        if seq:
            P[u] = P[u] + kout[r]
        else:
            P[u] = fma(kout[r], 1.0, P[u])
    return P


@njit(cache=True)
def row_sums_probe(X, offsets, counts):  # pragma: no cover - compiled
    """The kernels' ``np.add.reduceat(X, offsets, axis=0)`` (tests compare them)."""
    R = offsets.size
    nbc = X.shape[1]
    out = np.empty((R, nbc))
    buf = np.empty(X.shape[0])
    for r in range(R):
        for c in range(nbc):
            for q in range(counts[r]):
                buf[q] = X[offsets[r] + q, c]
            out[r, c] = reduceat_sum(buf, counts[r])
    return out
