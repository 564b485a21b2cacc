/* libFuzzer harness for the fixed-point variant (generated/fixed/kr6.h).
 *
 * Each input is read as a mode byte and little-endian 32-bit words. Mode bit 0
 * set: the words are mapped into the declared domain (KR6X_*_MIN/MAX), and
 * every kernel must return KR6X_OK. Clear: the words are used raw (mostly
 * outside the domain), and every kernel must return KR6X_OK or KR6X_CLAMPED,
 * the latter exactly when an input lies outside the domain. sincos gets a raw
 * word and must return |s|, |c| <= 1 + its bound (Q1.30); sqrt gets a raw word
 * and a scale and must return the correctly rounded root. Then forward_dynamics
 * (OK or CLAMPED as above), joint_velocity (the same, with DAMPED allowed, and
 * |qd_i| within the header's stated maximum on DAMPED), ik
 * (documented flags only, CLAMPED exactly when p or q_prev lies outside its box,
 * angles within the joint limits unless LIMITS, errors only UNREACHABLE and
 * SHOULDER_AXIS; and in-domain: the target fk_position(q) with q_prev = q gives back
 * q1 within the header's bound, as the representative nearest q_prev), ik_newton (max_iter 0..23 in-domain, -4..19 raw; statuses,
 * CLAMPED exactly when target, q_init, tol or max_iter is saturated, iterations,
 * q in the joint limits, the stopping rule re-checked by kr6x_fk_position) and
 * atan2 (|result| <= pi + its bound).
 *
 * Built with clang -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
 * -DKR6X_CHECK_RANGE: any signed overflow, bad shift or out-of-range int64 ->
 * int32 narrowing (the range analysis' claim) aborts. With
 * -DKR6X_FUZZ_STANDALONE a main() replays fixed-seed random inputs instead
 * (for gcc -fsanitize=undefined, no libFuzzer needed).
 */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "kr6.h"

typedef struct {
    const uint8_t *d;
    size_t n, pos;
} reader;

static int32_t next_word(reader *r)
{
    uint32_t w = 0u;
    int i;
    for (i = 0; i < 4; ++i) {
        uint32_t b = r->pos < r->n ? (uint32_t)r->d[r->pos] : 0u;
        r->pos++;
        w |= b << (8 * i);
    }
    /* uint32 -> int32 without implementation-defined conversion */
    return w <= (uint32_t)INT32_MAX ? (int32_t)w : (int32_t)(w - 2147483648u) - INT32_MAX - 1;
}

static int32_t into(int32_t w, int32_t lo, int32_t hi)
{
    uint32_t span = (uint32_t)((int64_t)hi - (int64_t)lo) + 1u;
    uint32_t u = (uint32_t)((int64_t)w - (int64_t)INT32_MIN);
    return (int32_t)((int64_t)lo + (int64_t)(u % span));
}

static int outside(const int32_t *x, const int32_t *lo, const int32_t *hi)
{
    int i, o = 0;
    for (i = 0; i < 3; ++i) {
        o |= x[i] < lo[i] || x[i] > hi[i];
    }
    return o;
}

static void expect(int st, int out)
{
    if (st != (out ? KR6X_CLAMPED : KR6X_OK)) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const int32_t qlo[3] = {KR6X_Q0_MIN, KR6X_Q1_MIN, KR6X_Q2_MIN};
    static const int32_t qhi[3] = {KR6X_Q0_MAX, KR6X_Q1_MAX, KR6X_Q2_MAX};
    /* the header defines an input's domain where a kernel of the variant takes it */
#ifdef KR6X_QD_FRAC
    static const int32_t vlo[3] = {KR6X_QD0_MIN, KR6X_QD1_MIN, KR6X_QD2_MIN};
    static const int32_t vhi[3] = {KR6X_QD0_MAX, KR6X_QD1_MAX, KR6X_QD2_MAX};
#endif
#ifdef KR6X_QDD_FRAC
    static const int32_t alo[3] = {KR6X_QDD0_MIN, KR6X_QDD1_MIN, KR6X_QDD2_MIN};
    static const int32_t ahi[3] = {KR6X_QDD0_MAX, KR6X_QDD1_MAX, KR6X_QDD2_MAX};
#endif
    reader r;
    int32_t q[3], qd[3], qdd[3], out[27], s, c, a;
    int i, mode, oq, oqd, oqdd;
    if (size < 1) {
        return 0;
    }
    r.d = data;
    r.n = size;
    r.pos = 1;
    mode = data[0] & 1;
    for (i = 0; i < 3; ++i) {
        q[i] = next_word(&r);
        qd[i] = next_word(&r);
        qdd[i] = next_word(&r);
        if (mode) {
            q[i] = into(q[i], qlo[i], qhi[i]);
#ifdef KR6X_QD_FRAC
            qd[i] = into(qd[i], vlo[i], vhi[i]);
#endif
#ifdef KR6X_QDD_FRAC
            qdd[i] = into(qdd[i], alo[i], ahi[i]);
#endif
        }
    }
    oq = outside(q, qlo, qhi);
#ifdef KR6X_QD_FRAC
    oqd = outside(qd, vlo, vhi);
#else
    oqd = 0;
#endif
#ifdef KR6X_QDD_FRAC
    oqdd = outside(qdd, alo, ahi);
#else
    oqdd = 0;
#endif
    (void)out; /* every use below may be left out */
    (void)qd;
    (void)qdd;
    (void)oqd;
    (void)oqdd;
    /* a model whose ranges one kernel's integers cannot hold has a variant without
     * it (the header's "not in this variant"): each kernel only where KR6X_HAS_ */
#ifdef KR6X_HAS_FK_POSE
    expect(kr6x_fk_pose(q, out), oq);
#endif
#ifdef KR6X_HAS_FK_POSITION
    expect(kr6x_fk_position(q, out), oq);
#endif
#ifdef KR6X_HAS_JACOBIAN
    expect(kr6x_jacobian(q, out), oq);
#endif
#ifdef KR6X_HAS_MASS_MATRIX
    expect(kr6x_mass_matrix(q, out), oq);
#endif
#ifdef KR6X_HAS_CORIOLIS_MATRICES
    expect(kr6x_coriolis_matrices(q, out), oq);
#endif
#ifdef KR6X_HAS_CORIOLIS
    expect(kr6x_coriolis(q, qd, out), oq || oqd);
#endif
#ifdef KR6X_HAS_GRAVITY
    expect(kr6x_gravity(q, out), oq);
#endif
#ifdef KR6X_HAS_INVERSE_DYNAMICS
    expect(kr6x_inverse_dynamics(q, qd, qdd, out), oq || oqd || oqdd);
#endif
#ifdef KR6X_HAS_ENERGY
    expect(kr6x_energy(q, qd, out), oq || oqd);
#endif
    /* the procedural kernels: forward dynamics, joint velocities, closed-form IK */
    {
#ifdef KR6X_HAS_FORWARD_DYNAMICS
        static const int32_t tlo[3] = {KR6X_TAU0_MIN, KR6X_TAU1_MIN, KR6X_TAU2_MIN};
        static const int32_t thi[3] = {KR6X_TAU0_MAX, KR6X_TAU1_MAX, KR6X_TAU2_MAX};
#endif
#ifdef KR6X_HAS_JOINT_VELOCITY
        static const int32_t wlo[3] = {KR6X_V0_MIN, KR6X_V1_MIN, KR6X_V2_MIN};
        static const int32_t whi[3] = {KR6X_V0_MAX, KR6X_V1_MAX, KR6X_V2_MAX};
#endif
#ifdef KR6X_HAS_IK
        static const int32_t plo[3] = {KR6X_P0_MIN, KR6X_P1_MIN, KR6X_P2_MIN};
        static const int32_t phi[3] = {KR6X_P0_MAX, KR6X_P1_MAX, KR6X_P2_MAX};
        int op, oqp, branch;
#endif
        int32_t tau[3], v[3], p[3], qp[3], o3[3];
        int st;
        for (i = 0; i < 3; ++i) {
            tau[i] = next_word(&r);
            v[i] = next_word(&r);
            p[i] = next_word(&r);
            qp[i] = next_word(&r);
            if (mode) {
#ifdef KR6X_HAS_FORWARD_DYNAMICS
                tau[i] = into(tau[i], tlo[i], thi[i]);
#endif
#ifdef KR6X_HAS_JOINT_VELOCITY
                v[i] = into(v[i], wlo[i], whi[i]);
#endif
#ifdef KR6X_HAS_IK
                p[i] = into(p[i], plo[i], phi[i]);
#endif
                qp[i] = into(qp[i], qlo[i], qhi[i]);
            }
        }
        (void)tau;
        (void)v;
        (void)p;
        (void)qp;
        (void)st;
#ifdef KR6X_HAS_FORWARD_DYNAMICS
        expect(kr6x_forward_dynamics(q, qd, tau, o3), oq || oqd || outside(tau, tlo, thi));
#endif
#ifdef KR6X_HAS_JOINT_VELOCITY
        st = kr6x_joint_velocity(q, v, o3);
        expect(st & ~KR6X_DAMPED, oq || outside(v, wlo, whi));
        for (i = 0; i < 3; ++i) {
            /* |qd| within its documented range (the format's, the header's Qm.f) */
            if (o3[i] == INT32_MIN) {
                abort();
            }
            /* the damped branch: |qd_i| within the maximum the header states */
            if ((st & KR6X_DAMPED) != 0 && (o3[i] > KR6X_JOINT_VELOCITY_QD_DAMPED_MAX ||
                                            o3[i] < -KR6X_JOINT_VELOCITY_QD_DAMPED_MAX)) {
                abort();
            }
        }
#endif
#ifdef KR6X_HAS_IK
        branch = (int)(data[0] >> 1) & 3;
        op = outside(p, plo, phi);
        oqp = outside(qp, qlo, qhi);
        st = kr6x_ik(p, qp, branch, o3);
        if (st < 0) {
            if (st != KR6X_E_UNREACHABLE && st != KR6X_E_SHOULDER_AXIS) {
                abort();
            }
        } else {
            int lim = 0;
            if (((st & KR6X_CLAMPED) != 0) != (op || oqp)) {
                abort();
            }
            if ((st & ~(KR6X_BOUNDARY | KR6X_BASE_AXIS | KR6X_LIMITS | KR6X_CLAMPED)) != 0) {
                abort();
            }
            for (i = 0; i < 3; ++i) {
                /* in the joint limits, or LIMITS */
                if ((o3[i] < qlo[i] || o3[i] > qhi[i]) && (st & KR6X_LIMITS) == 0) {
                    abort();
                }
                /* on or beyond a limit (an angle just outside rounds onto it) */
                lim |= o3[i] <= qlo[i] || o3[i] >= qhi[i];
            }
            /* and LIMITS only for a solution that leaves the limits */
            if ((st & KR6X_LIMITS) != 0 && !lim) {
                abort();
            }
        }
#endif
#if defined(KR6X_HAS_IK) && defined(KR6X_HAS_FK_POSITION)
        /* the IK against the angles that made its target: p = fk_position(q) with q in the
         * domain, q_prev = q, the branch of q (over the shoulder when the wrist's radial
         * coordinate x cos q1 + y sin q1 is negative). On a success off the base axis q1
         * is the representative nearest q_prev[0] = q1 (not one a turn away) and lies
         * within the header's bound KR6X_IK_Q0_ERR of atan2(y, x) of the exact target,
         * which is within asin(|d| / rho) <= 1.01 |d| / rho (|d| / rho <= 0.1) of q1,
         * |d| <= the fk_position bounds of x and y (+ their rescaling to p's format). */
        if (mode) {
            int32_t pk[3], pq[3], qk[3];
            int64_t rho = 0, exy, tol;
            int sk;
            (void)kr6x_fk_position(q, pk);
            for (i = 0; i < 3; ++i) {
                pq[i] = KR6X_P_FROM_FK_POSITION_P(pk[i]);
            }
            kr6x_sincos(q[0], &s, &c);
            for (i = 0; i < 2; ++i) {
                rho = (pq[i] < 0 ? -(int64_t)pq[i] : (int64_t)pq[i]) > rho
                          ? (pq[i] < 0 ? -(int64_t)pq[i] : (int64_t)pq[i]) : rho; /* <= |(x, y)| */
            }
#if KR6X_P_FRAC >= KR6X_FK_POSITION_P_FRAC
            exy = ((int64_t)KR6X_FK_POSITION_P0_ERR + KR6X_FK_POSITION_P1_ERR)
                      * ((int64_t)1 << (KR6X_P_FRAC - KR6X_FK_POSITION_P_FRAC)) + 2;
#else
            exy = ((int64_t)KR6X_FK_POSITION_P0_ERR + KR6X_FK_POSITION_P1_ERR)
                      / ((int64_t)1 << (KR6X_FK_POSITION_P_FRAC - KR6X_P_FRAC)) + 3;
#endif
            sk = kr6x_ik(pq, q, ((int64_t)pq[0] * c + (int64_t)pq[1] * s) < 0 ? 2 : 0, qk);
            if (sk >= 0 && (sk & KR6X_BASE_AXIS) == 0 && 10 * exy <= rho) {
                tol = KR6X_IK_Q0_ERR + exy * 101 * ((int64_t)1 << KR6X_Q_FRAC) / (100 * rho) + 2;
                /* q1 near a limit may legitimately come back a turn away (into the limits) */
                if ((int64_t)q[0] - qlo[0] > 2 * tol && (int64_t)qhi[0] - q[0] > 2 * tol &&
                    ((int64_t)qk[0] - q[0] > tol || (int64_t)q[0] - qk[0] > tol)) {
                    abort();
                }
            }
        }
#endif
        /* Newton IK: status OK (| CLAMPED exactly when an input is saturated) or
         * E_NOT_CONVERGED with iterations == max_iter; q within the joint limits; on a
         * success the computed residual |fk_position(q) - target| <= tol exactly */
#ifdef KR6X_HAS_IK_NEWTON
        {
            static const int32_t nlo[3] = {KR6X_TARGET0_MIN, KR6X_TARGET1_MIN, KR6X_TARGET2_MIN};
            static const int32_t nhi[3] = {KR6X_TARGET0_MAX, KR6X_TARGET1_MAX, KR6X_TARGET2_MAX};
            int32_t tg[3], qi[3], tol = next_word(&r), tc[3], pk[3];
            int mi = (int)(uint8_t)next_word(&r) % 24 - (mode ? 0 : 4), iters = -1, ot;
            for (i = 0; i < 3; ++i) {
                tg[i] = next_word(&r);
                qi[i] = next_word(&r);
                if (mode) {
                    tg[i] = into(tg[i], nlo[i], nhi[i]);
                    qi[i] = into(qi[i], qlo[i], qhi[i]);
                }
            }
            if (mode) {
                tol = into(tol, 0, (int32_t)1 << (10 + ((data[size - 1] >> 3) & 15)));
            }
            ot = outside(tg, nlo, nhi) || outside(qi, qlo, qhi) || tol < 0 || mi < 0;
            st = kr6x_ik_newton(tg, qi, tol, mi, o3, &iters);
            mi = mi < 0 ? 0 : mi;
            if (st == KR6X_E_NOT_CONVERGED) {
                if (iters != mi) {
                    abort();
                }
            } else if (st != (ot ? KR6X_CLAMPED : KR6X_OK) || iters < 0 || iters > mi) {
                abort();
            }
            if (outside(o3, qlo, qhi)) {
                abort();
            }
            if (st >= 0) {
                int64_t e2 = 0, tl = tol < 0 ? 0 : tol;
                (void)kr6x_fk_position(o3, pk);
                for (i = 0; i < 3; ++i) {
                    tc[i] = tg[i] < nlo[i] ? nlo[i] : (tg[i] > nhi[i] ? nhi[i] : tg[i]);
                    e2 += ((int64_t)pk[i] - tc[i]) * ((int64_t)pk[i] - tc[i]) / 4;
                }
                if (e2 > tl * tl / 4) {
                    abort();
                }
            }
        }
#endif
#ifdef KR6X_HAS_IK /* kr6x_atan2 comes with the closed-form IK */
        {
            int32_t ya = next_word(&r), xa = next_word(&r);
            kr6x_atan2(ya, xa, &s);
        }
        if (s > 1686629715 || s < -1686629715) { /* |atan2| <= pi + bound, Q2.29 */
            abort();
        }
#endif
    }
    a = next_word(&r);
    kr6x_sincos(a, &s, &c);
    /* |sin|, |cos| <= 1 + bound: 2^30 + 2 in Q1.30 */
    if (s > 1073741826 || s < -1073741826 || c > 1073741826 || c < -1073741826) {
        abort();
    }
    /* sqrt: round(sqrt(N)) = x iff (2x - 1)^2 <= 4N <= (2x + 1)^2 */
    {
        int32_t w = next_word(&r), x;
        int sh = (int)(data[size - 1] % 31u);
        kr6x_sqrt(w, sh, &x);
        if (w <= 0) {
            if (x != 0) {
                abort();
            }
        } else {
            uint64_t n4 = ((uint64_t)w << sh) * 4u, x2 = 2u * (uint64_t)x;
            if (x < 0 || (x2 > 0u && (x2 - 1u) * (x2 - 1u) > n4) || (x2 + 1u) * (x2 + 1u) < n4) {
                abort();
            }
        }
    }
    return 0;
}

#ifdef KR6X_FUZZ_STANDALONE
#include <stdio.h>
#ifndef KR6X_FUZZ_N
#define KR6X_FUZZ_N 200000L
#endif
int main(int argc, char **argv)
{
    uint8_t buf[128];
    uint64_t x = 0x9e3779b97f4a7c15u;
    long n = argc > 1 ? atol(argv[1]) : KR6X_FUZZ_N, k;
    size_t j;
    (void)argv;
    for (k = 0; k < n; ++k) {
        for (j = 0; j < sizeof buf; ++j) {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            buf[j] = (uint8_t)(x >> 56);
        }
        if (k < 8) { /* extremes: all 0x00, 0xff, 0x7f.., 0x80.. words */
            for (j = 1; j < sizeof buf; ++j) {
                buf[j] = (uint8_t)(k < 2 ? 0x00 : k < 4 ? 0xff : ((j - 1) % 4 == 3 ? (k < 6 ? 0x7f : 0x80) : (k < 6 ? 0xff : 0x00)));
            }
            buf[0] = (uint8_t)k;
        }
        (void)LLVMFuzzerTestOneInput(buf, sizeof buf);
    }
    /* every check aborts on failure: reaching here means all inputs passed */
    printf("%ld passed, 0 failed\n", n);
    return 0;
}
#endif
