"""The synapse loops of the lane kernels, written as LLVM vector code (numba intrinsics).

`network.py`'s `forward` and `update` hold the plain scalar form of every loop here, and that
is the reference: without numba, and for a single network, it is what runs. With B > 1 lanes
a loop over the synapses kj does the same scalar operations in every lane b, so each step is
one B-wide vector operation. numba compiles with LLVM's SLP vectoriser off (numba PR #8852)
and its loop vectoriser cannot see lanes that are fully unrolled, so these loops stayed
scalar; here each step is written as one vector instruction. A lane computes exactly the IEEE
operations of the scalar form, in the same order (no fused multiply-add, no reassociation),
so the results are the same bit for bit, which the equivalence tests check (lanes against
single networks). All arrays are C-contiguous, the lane axis last.
"""

from __future__ import annotations

from .jit import HAVE_NUMBA, numba

forward_synapses_simd = backprop_simd = update_synapses_simd = None  # without numba

if HAVE_NUMBA and not numba.config.DISABLE_JIT:
    from llvmlite import ir
    from numba import types
    from numba.core import cgutils
    from numba.core.extending import intrinsic

    F64, I64, I8 = ir.DoubleType(), ir.IntType(64), ir.IntType(8)

    def _typed(lanes, floats, codes=()):
        """The lane count, if `lanes` is a literal, `floats` are C-contiguous float64 arrays
        and `codes` the rule codes (int64 basis, bool flags; see network.rule_lanes)."""
        if not isinstance(lanes, types.IntegerLiteral):
            return None  # numba retries with the literal value
        wanted = [(t, types.float64) for t in floats]
        wanted += zip(codes, (types.int64, types.boolean, types.boolean))
        if not all(isinstance(t, types.Array) and t.layout == "C" and t.dtype == dtype
                   for t, dtype in wanted):
            return None
        return lanes.literal_value

    class _Lanes:
        """B-wide vector loads, stores and constants over numba arrays' data."""

        def __init__(self, context, builder, signature, args, n_lanes, n_arrays):
            self.b, self.n = builder, n_lanes
            self.vec = ir.VectorType(F64, n_lanes)
            self.data = [context.make_array(t)(context, builder, value=v)
                         for t, v in zip(signature.args[:n_arrays], args[:n_arrays])]
            self.width = ir.Constant(I64, n_lanes)

        def shape(self, i):
            return cgutils.unpack_tuple(self.b, self.data[i].shape)

        def ptr(self, i, offset, ty=None):
            ptr = self.b.gep(self.data[i].data, [offset])
            return self.b.bitcast(ptr, (ty or self.vec).as_pointer())

        def load(self, i, row, ty=None):  # lanes [row B, row B + B) of array i
            return self.b.load(self.ptr(i, self.b.mul(row, self.width), ty), align=8)

        def store(self, value, i, row):
            self.b.store(value, self.ptr(i, self.b.mul(row, self.width)), align=8)

        def scalar(self, i, index):
            return self.b.load(self.b.gep(self.data[i].data, [index]))

        def splat(self, x):
            one = self.b.insert_element(ir.Constant(self.vec, ir.Undefined), x,
                                        ir.Constant(ir.IntType(32), 0))
            return self.b.shuffle_vector(one, ir.Constant(self.vec, ir.Undefined),
                                         ir.Constant(ir.VectorType(ir.IntType(32), self.n),
                                                     None))

        def zero(self):
            return ir.Constant(self.vec, None)

        def sums_over_k(self, out, y, n_k, n_out, factor):
            """out[j] = the sum over k, in order, of y~_k factor(kj), for every j: the sums
            over the synapses into output j that eq. 2 and update's e_j take."""
            with cgutils.for_range(self.b, n_out) as j_loop:
                self.store(self.zero(), out, j_loop.index)
            with cgutils.for_range(self.b, n_k) as k_loop:
                y_k = self.load(y, k_loop.index)
                with cgutils.for_range(self.b, n_out) as j_loop:
                    j = j_loop.index
                    term = self.b.fmul(y_k, factor(self.b.add(self.b.mul(k_loop.index, n_out),
                                                              j)))
                    self.store(self.b.fadd(self.load(out, j), term), out, j)

        def mask(self, i, ty):  # per lane: basis == SS (int64 codes), or a flag on (bool)
            ptr = self.ptr(i, ir.Constant(I64, 0), ir.VectorType(ty, self.n))
            flags = self.b.load(ptr, align=ty.width // 8)
            zero = ir.Constant(ir.VectorType(ty, self.n), None)
            return self.b.icmp_unsigned("==" if ty is I64 else "!=", flags, zero)

    @intrinsic
    def forward_synapses_simd(typingctx, W, S, z, y, eps, o, lanes):
        """forward's output block: eps_kj = sigma_kj z_kj (eq. 1), o_j = sum over k of
        y~_k (w_kj + eps_kj) (the sum of eq. 2, k in order). W, S, eps (K, J, B), z (K, J),
        y (K, B), o (J, B)."""
        n_lanes = _typed(lanes, (W, S, z, y, eps, o))
        if n_lanes is None:
            return None

        def codegen(context, builder, signature, args):
            v = _Lanes(context, builder, signature, args, n_lanes, 6)
            n_k, n_out = v.shape(0)[:2]

            def w_plus_eps(kj):  # stores eps_kj = sigma_kj z_kj on the way
                e = builder.fmul(v.load(1, kj), v.splat(v.scalar(2, kj)))
                v.store(e, 4, kj)
                return builder.fadd(v.load(0, kj), e)
            v.sums_over_k(5, 3, n_k, n_out, w_plus_eps)
            return context.get_dummy_value()

        return types.void(W, S, z, y, eps, o, lanes), codegen

    @intrinsic
    def backprop_simd(typingctx, W, eps, y, a, e, delta, n_hidden, lanes):
        """update's error terms: e_j = a (sum over k of y~_k eps_kj) / K, then the sums
        delta_h = sum over j of w_hj e_j (scaled afterwards). W, eps (K, J, B), y (K, B),
        a (B,), e (J, B), delta (H, B)."""
        n_lanes = _typed(lanes, (W, eps, y, a, e, delta))
        if n_lanes is None:
            return None

        def codegen(context, builder, signature, args):
            v = _Lanes(context, builder, signature, args, n_lanes, 6)
            n_k, n_out = v.shape(0)[:2]
            v.sums_over_k(4, 2, n_k, n_out, lambda kj: v.load(1, kj))
            a_ = v.load(3, ir.Constant(I64, 0))
            k_float = v.splat(builder.sitofp(n_k, F64))
            with cgutils.for_range(builder, n_out) as j_loop:
                j = j_loop.index
                v.store(builder.fdiv(builder.fmul(a_, v.load(4, j)), k_float), 4, j)
            with cgutils.for_range(builder, args[6]) as h_loop:
                h = h_loop.index
                v.store(v.zero(), 5, h)
                with cgutils.for_range(builder, n_out) as j_loop:
                    j = j_loop.index
                    hj = builder.add(builder.mul(h, n_out), j)
                    term = builder.fmul(v.load(0, hj), v.load(4, j))
                    v.store(builder.fadd(v.load(5, h), term), 5, h)
            return context.get_dummy_value()

        return types.void(W, eps, y, a, e, delta, n_hidden, lanes), codegen

    @intrinsic
    def update_synapses_simd(typingctx, W, S, eps, y, z, a, basis, sigma_input, weight_input,
                             eta_w, eta_sigma, c_sigma, lanes):
        """update's output-layer learning, every synapse kj: w += eta_w delta_w (eqs. 4/5, 6),
        sigma by eqs. 7-11, lane b with its own rule codes. W, S, eps (K, J, B), y (K, B),
        z (K, J), a and the codes (B,)."""
        n_lanes = _typed(lanes, (W, S, eps, y, z, a), (basis, sigma_input, weight_input))
        if n_lanes is None:
            return None

        def codegen(context, builder, signature, args):
            v = _Lanes(context, builder, signature, args, n_lanes, 9)
            eta_w, eta_sigma, c_sigma = args[9:12]
            n_k, n_out = v.shape(0)[:2]
            a_ = v.load(5, ir.Constant(I64, 0))
            is_ss, sigma_in, weight_in = v.mask(6, I64), v.mask(7, I8), v.mask(8, I8)
            eta_w_ = v.splat(eta_w)
            eta_sigma_a = builder.fmul(v.splat(eta_sigma), a_)  # eq. 11: (eta_sigma a) d
            fabs = builder.module.declare_intrinsic("llvm.fabs", [F64])
            with cgutils.for_range(builder, n_k) as k_loop:
                k = k_loop.index
                y_k = v.load(3, k)
                a_y = builder.select(weight_in, builder.fmul(a_, y_k), a_)  # eq. 5 / 4
                with cgutils.for_range(builder, n_out) as j_loop:
                    kj = builder.add(builder.mul(k, n_out), j_loop.index)
                    z_kj = v.scalar(4, kj)
                    sigma = v.load(1, kj)
                    d_w = builder.fmul(a_y, v.load(2, kj))
                    # the sigma core, eqs. 7-10: SS sigma (|z| - c_sigma), RS sigma (z^2 - 1)
                    core_ss = builder.fsub(builder.call(fabs, [z_kj]), c_sigma)
                    core_rs = builder.fsub(builder.fmul(z_kj, z_kj), ir.Constant(F64, 1.0))
                    g = builder.fmul(sigma, builder.select(is_ss, v.splat(core_ss),
                                                           v.splat(core_rs)))
                    d_sigma = builder.select(sigma_in, builder.fmul(y_k, g), g)
                    v.store(builder.fadd(v.load(0, kj), builder.fmul(eta_w_, d_w)), 0, kj)
                    s = builder.fadd(sigma, builder.fmul(eta_sigma_a, d_sigma))
                    positive = builder.fcmp_ordered(">", s, v.zero())  # max(0, s), eq. 11
                    v.store(builder.select(positive, s, v.zero()), 1, kj)
            return context.get_dummy_value()

        f64 = types.float64  # integral hyper-parameters are converted, as in the scalar code
        return (types.void(W, S, eps, y, z, a, basis, sigma_input, weight_input, f64, f64, f64,
                           lanes), codegen)
