/* Pure-C test runner of the generated kernels against the golden vectors.
 *
 * Built once per variant against <GEN>/<variant>/ (the kernels) and
 * <GEN>/golden/ (kr6gen/golden.py): f64 as C89, f32 as C99 with -DKR6G_F32.
 * Any serial arm: the golden header gives the number of joints (KR6G_NJ),
 * every kernel's argument sizes (KR6G_SIZE_<kernel>_<argument>), the joint
 * kinds and the chain as a table of factors. No Python, no allocation; runs
 * on a host and, through semihosting, on a Cortex-M4F under qemu. Every golden
 * vector is one test; it passes when every status, every output (finite,
 * within its tolerance) and every stated property holds. The last line
 * printed is exactly "N passed, N failed"; the exit status is non-zero on any
 * failure.
 *
 * The runner itself computes FK residuals and comparisons in double (in the
 * f32 build too), with an FK of its own (fk_ref: the product of the chain's
 * factors), independent of the kernels: only the kernel object is held to
 * single precision.
 */
#include <math.h>
#include <stdio.h>

/* the model's headers: <prefix>.h of the variant, <prefix>_golden.h */
#ifndef KR6G_KERNELS_INCLUDE
#define KR6G_KERNELS_INCLUDE "kr6.h"
#endif
#ifndef KR6G_GOLDEN_INCLUDE
#define KR6G_GOLDEN_INCLUDE "kr6_golden.h"
#endif
#include KR6G_KERNELS_INCLUDE
#include KR6G_GOLDEN_INCLUDE

#ifdef KR6G_F32
#ifndef KR6G_KERNELS_F32
#error "KR6G_F32 set but the kernel header is not the f32 variant: check the include path"
#endif
typedef float real;
#define VI 1
#define VNAME "f32"
#else
#ifndef KR6G_KERNELS_F64
#error "the kernel header is not the f64 variant: check the include path (or define KR6G_F32)"
#endif
typedef double real;
#define VI 0
#define VNAME "f64"
#endif

#define NJ KR6G_NJ

static int n_passed = 0;
static int n_failed = 0;
static int verbose = 0;

/* ---------------------------------------------------------------------- */
/* small helpers                                                          */

static int finite_d(double x)
{
    return (x == x) && (x - x == 0.0);
}

static int finite_n(const double *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!finite_d(x[i])) {
            return 0;
        }
    }
    return 1;
}

static real nonfinite(int kind)
{
    volatile double big = HUGE_VAL;
    double v = kind == 1 ? big - big : (kind == 2 ? big : -big);
    return (real)v;
}

static void fill_nan(real *a, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        a[i] = nonfinite(1);
    }
}

/* The golden inputs are float32 numbers: the cast to real must be exact. */
static int load(real *dst, const double *src, int n)
{
    int i, exact = 1;
    for (i = 0; i < n; ++i) {
        dst[i] = (real)src[i];
        if ((double)dst[i] != src[i]) {
            exact = 0;
        }
    }
    return exact;
}

/* Argument `arg` (1-based) of n scalars gets the case's non-finite value; 0 if the
 * case names an index outside it (a malformed golden file). */
static int poison(const int p[3], int arg, real *a, int n)
{
    if (p[0] == arg) {
        if (p[1] < 0 || p[1] >= n) {
            return 0;
        }
        a[p[1]] = nonfinite(p[2]);
    }
    return 1;
}

static double norm_n(const double *a, int n)
{
    double s = 0.0;
    int i;
    for (i = 0; i < n; ++i) {
        s += a[i] * a[i];
    }
    return sqrt(s);
}

/* |a - b|_2 */
static double dist_n(const double *a, const double *b, int n)
{
    double s = 0.0, d;
    int i;
    for (i = 0; i < n; ++i) {
        d = a[i] - b[i];
        s += d * d;
    }
    return sqrt(s);
}

static int equal_n(const real *a, const double *b, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!((double)a[i] == b[i])) {
            return 0;
        }
    }
    return 1;
}

static int zero_n(const double *a, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(a[i] == 0.0)) {
            return 0;
        }
    }
    return 1;
}

static void to_double(double *dst, const real *src, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        dst[i] = (double)src[i];
    }
}

/* The chain's FK in double: R <- R F and p <- p + R e_axis d for the factors of
 * kr6g_chain from the base frame (R = I, p = 0), the position of the chain's
 * end [m]. Its rounding is within KR6G_FK_ERROR (kr6gen.golden.fk_table_error),
 * which every residual tolerance includes. */
static void fk_ref_pose(const double q[NJ], double R[3][3], double p[3])
{
    double x, c, s, a, b;
    int f, i, k, u, w;
    for (i = 0; i < 3; ++i) {
        for (k = 0; k < 3; ++k) {
            R[i][k] = i == k ? 1.0 : 0.0;
        }
        p[i] = 0.0;
    }
    for (f = 0; f < KR6G_NFACTORS; ++f) {
        const kr6g_factor *F = &kr6g_chain[f];
        k = F->axis;
        x = F->joint < 0 ? F->value : (F->sign < 0 ? -q[F->joint] : q[F->joint]);
        if (F->kind == 1) {
            for (i = 0; i < 3; ++i) {
                p[i] += R[i][k] * x;
            }
        } else {
            /* about axis k: the columns u = k + 1, w = k + 2 (cyclic) turn by x */
            c = cos(x);
            s = sin(x);
            u = (k + 1) % 3;
            w = (k + 2) % 3;
            for (i = 0; i < 3; ++i) {
                a = R[i][u];
                b = R[i][w];
                R[i][u] = a * c + b * s;
                R[i][w] = b * c - a * s;
            }
        }
    }
}

static void fk_ref(const double q[NJ], double p[3])
{
    double R[3][3];
    fk_ref_pose(q, R, p);
}

static double fk_residual(const real *q, const double target[3])
{
    double qq[NJ], p[3];
    to_double(qq, q, NJ);
    fk_ref(qq, p);
    return dist_n(p, target, 3);
}

static void result(const char *kernel, int index, const char *what, int ok, const char *why)
{
    if (ok) {
        ++n_passed;
        if (verbose) {
            printf("ok   %s[%d] %s\n", kernel, index, what);
        }
    } else {
        ++n_failed;
        printf("FAIL %s[%d] %s: %s\n", kernel, index, what, why);
    }
}

/* ---------------------------------------------------------------------- */
/* the header's own consistency                                           */

static void check_status_codes(void)
{
    int ok = 1;
#define CHECK_CODE(name, value) \
    if ((name) != (value)) {    \
        ok = 0;                 \
    }
    KR6G_STATUS_CODES(CHECK_CODE)
#undef CHECK_CODE
    result("status_codes", 0, "header status codes match the golden file", ok,
           "the kernels' header and the golden header disagree");
}

/* The factor table: every joint's factor exactly once, of its joint's kind, and
 * every field in range (the FK residuals read it). */
static void check_chain_table(void)
{
    int seen[NJ], f, j, ok = 1;
    char why[160];
    why[0] = '\0';
    for (j = 0; j < NJ; ++j) {
        seen[j] = 0;
    }
    for (f = 0; f < KR6G_NFACTORS; ++f) {
        const kr6g_factor *F = &kr6g_chain[f];
        if (F->kind < 0 || F->kind > 1 || F->axis < 0 || F->axis > 2 ||
            (F->sign != 1 && F->sign != -1) || F->joint < -1 || F->joint >= NJ ||
            !finite_d(F->value)) {
            ok = 0;
            sprintf(why, "factor %d out of range", f);
        } else if (F->joint >= 0) {
            ++seen[F->joint];
            if (F->kind != kr6g_joint_kind[F->joint]) {
                ok = 0;
                sprintf(why, "factor %d moves joint %d against its kind", f, F->joint);
            }
        }
    }
    for (j = 0; j < NJ; ++j) {
        if (seen[j] != 1) {
            ok = 0;
            sprintf(why, "joint %d appears %d times in the chain", j, seen[j]);
        }
    }
    result("chain_table", 0, "the chain's factors name each joint once, of its kind", ok, why);
}

/* ---------------------------------------------------------------------- */
/* expression kernels                                                     */

typedef void (*expr_fn)(const real *q, const real *qd, const real *qdd, const real *pl,
                        real *out);

#define CALL_1(name) KR6G_FN(name)(q, o)
#define CALL_2(name) KR6G_FN(name)(q, qd, o)
#define CALL_3(name) KR6G_FN(name)(q, qd, qdd, o)
/* the runtime payload kernels: the payload after their (q, qd, qdd) prefix */
#define PCALL_1(name) KR6G_FN(name)(q, p, o)
#define PCALL_2(name) KR6G_FN(name)(q, qd, p, o)
#define PCALL_3(name) KR6G_FN(name)(q, qd, qdd, p, o)

/* Exact-size local arrays (so the sanitizers see any access out of bounds);
 * outputs pre-filled with NaN, so an output the kernel does not write fails. */
#define DEFINE_WRAP_WITH(name, nin, nout, CALL)                                \
    static void wrap_##name(const real *iq, const real *iqd, const real *iqdd, \
                            const real *ipl, real *out)                        \
    {                                                                          \
        real q[NJ], qd[NJ], qdd[NJ], p[KR6G_NPAYLOAD], o[nout];                \
        int i;                                                                 \
        for (i = 0; i < NJ; ++i) {                                             \
            q[i] = iq[i];                                                      \
            qd[i] = iqd[i];                                                    \
            qdd[i] = iqdd[i];                                                  \
        }                                                                      \
        for (i = 0; i < KR6G_NPAYLOAD; ++i) {                                  \
            p[i] = ipl[i];                                                     \
        }                                                                      \
        fill_nan(o, nout);                                                     \
        CALL##nin(name);                                                       \
        (void)qd;                                                              \
        (void)qdd;                                                             \
        (void)p;                                                               \
        for (i = 0; i < nout; ++i) {                                           \
            out[i] = o[i];                                                     \
        }                                                                      \
    }
#define DEFINE_WRAP(name, nin, nout) DEFINE_WRAP_WITH(name, nin, nout, CALL_)
#define DEFINE_PWRAP(name, nin, nout) DEFINE_WRAP_WITH(name, nin, nout, PCALL_)
KR6G_EXPR_KERNELS(DEFINE_WRAP)
KR6G_PAYLOAD_KERNELS(DEFINE_PWRAP)

static void check_expr(const char *name, expr_fn f, int nout, const double *expected,
                       const double *tol)
{
    int i, k, worst_i = 0, worst_k = 0;
    double worst = 0.0;
    for (i = 0; i < KR6G_N; ++i) {
        real q[NJ], qd[NJ], qdd[NJ], pl[KR6G_NPAYLOAD], out[KR6G_MAX_OUT];
        int ok = 1, exact;
        char why[160];
        why[0] = '\0';
        exact = load(q, kr6g_q[i], NJ) & load(qd, kr6g_qd[i], NJ) & load(qdd, kr6g_qdd[i], NJ);
#ifdef KR6G_HAS_PAYLOAD
        exact &= load(pl, kr6g_payload[i], KR6G_NPAYLOAD);
#else
        fill_nan(pl, KR6G_NPAYLOAD); /* no kernel reads it */
#endif
        f(q, qd, qdd, pl, out);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable");
        }
        for (k = 0; k < nout; ++k) {
            double got = (double)out[k], e = expected[i * nout + k], t = tol[i * nout + k];
            double err = fabs(got - e);
            double ratio = err == 0.0 ? 0.0 : (t > 0.0 ? err / t : HUGE_VAL);
            if (!finite_d(got)) {
                ok = 0;
                sprintf(why, "output %d not finite", k);
                ratio = HUGE_VAL;
            } else if (!(err <= t)) {
                ok = 0;
                sprintf(why, "output %d = %.17g, expected %.17g, |err| %.3g > tol %.3g", k, got,
                        e, err, t);
            }
            if (ratio > worst) {
                worst = ratio;
                worst_i = i;
                worst_k = k;
            }
        }
        result(name, i, "golden vector", ok, why);
    }
    printf("%-18s %3d vectors  worst err/tol %.3g (vector %d, output %d)\n", name, KR6G_N,
           worst, worst_i, worst_k);
}

/* ---------------------------------------------------------------------- */
/* procedural kernels                                                     */

static void check_ik(void)
{
#ifdef KR6G_N_IK
    int i;
    double worst_res = 0.0, worst_ang = 0.0;
    for (i = 0; i < KR6G_N_IK; ++i) {
        const kr6g_ik_case *c = &kr6g_ik_cases[i];
        real p[KR6G_SIZE_ik_p], qp[KR6G_SIZE_ik_q_prev], q[KR6G_SIZE_ik_q];
        double qd[KR6G_SIZE_ik_q], res, ang;
        int st, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(p, c->p[VI], KR6G_SIZE_ik_p) & load(qp, c->q_prev, KR6G_SIZE_ik_q_prev);
        exact &= poison(c->poison, 1, p, KR6G_SIZE_ik_p) &
                 poison(c->poison, 2, qp, KR6G_SIZE_ik_q_prev);
        fill_nan(q, KR6G_SIZE_ik_q);
        st = KR6G_FN(ik)(p, qp, c->branch, q);
        to_double(qd, q, KR6G_SIZE_ik_q);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable, or a poison index outside it");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d", st, c->status[VI]);
        }
        if (!finite_n(qd, KR6G_SIZE_ik_q)) {
            ok = 0;
            sprintf(why, "q not finite");
        }
        if (c->mode == 0 || c->mode == 1 || c->mode == 3) {
            res = fk_residual(q, c->p[VI]);
            if (res / c->res_tol[VI] > worst_res) {
                worst_res = res / c->res_tol[VI];
            }
            if (!(res <= c->res_tol[VI])) {
                ok = 0;
                sprintf(why, "FK residual %.3g m > %.3g m", res, c->res_tol[VI]);
            }
        }
        if (c->mode == 0 || c->mode == 3) {
            /* mode 3 (base axis): q[0] is q_prev's, the others are compared */
            ang = c->mode == 3 ? dist_n(qd + 1, c->q + 1, KR6G_SIZE_ik_q - 1)
                               : dist_n(qd, c->q, KR6G_SIZE_ik_q);
            if (ang / c->ang_tol[VI] > worst_ang) {
                worst_ang = ang / c->ang_tol[VI];
            }
            if (!(ang <= c->ang_tol[VI])) {
                ok = 0;
                sprintf(why, "|q - q_expected| = %.3g rad > %.3g rad", ang, c->ang_tol[VI]);
            }
        }
        if (c->mode == 2 && !equal_n(q, c->q_prev, KR6G_SIZE_ik_q)) {
            ok = 0;
            sprintf(why, "q != q_prev");
        }
        if (c->mode == 3 && !((double)q[0] == c->q_prev[0])) {
            ok = 0;
            sprintf(why, "q[0] = %.17g != q_prev[0]", qd[0]);
        }
        if (c->mode == 4 && !zero_n(qd, KR6G_SIZE_ik_q)) {
            ok = 0;
            sprintf(why, "q != 0 with a non-finite q_prev");
        }
        result("ik", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst residual/tol %.3g, angle/tol %.3g\n", "ik", KR6G_N_IK,
           worst_res, worst_ang);
#endif
}

#if defined(KR6G_N_POSE) || defined(KR6G_N_POSE_NEWTON)
/* The angle [rad] between the orientations Rt (row-major) and R: of Rt^T R, from
 * its skew part and trace (exact for small angles). */
static double rot_distance(const double Rt[9], double R[3][3])
{
    double M[3][3], w0, w1, w2;
    int i, k;
    for (i = 0; i < 3; ++i) {
        for (k = 0; k < 3; ++k) {
            M[i][k] = Rt[i] * R[0][k] + Rt[3 + i] * R[1][k] + Rt[6 + i] * R[2][k];
        }
    }
    w0 = 0.5 * (M[2][1] - M[1][2]);
    w1 = 0.5 * (M[0][2] - M[2][0]);
    w2 = 0.5 * (M[1][0] - M[0][1]);
    return atan2(sqrt(w0 * w0 + w1 * w1 + w2 * w2), 0.5 * (M[0][0] + M[1][1] + M[2][2] - 1.0));
}
#endif

static void check_pose(void)
{
#ifdef KR6G_N_POSE
    int i, j, s;
    double worst_res = 0.0, worst_ang = 0.0;
    for (i = 0; i < KR6G_N_POSE; ++i) {
        const kr6g_pose_case *c = &kr6g_pose_cases[i];
        real R[9], p[3], qp[6], q[48], qn[6];
        int st[8], n, sn, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(R, c->R[VI], 9) & load(p, c->p[VI], 3) & load(qp, c->q_prev, 6);
        exact &= poison(c->poison, 1, R, 9) & poison(c->poison, 2, p, 3) &
                 poison(c->poison, 3, qp, 6);
        fill_nan(q, 48);
        fill_nan(qn, 6);
        for (s = 0; s < 8; ++s) {
            st[s] = 12345;
        }
        n = KR6G_FN(ik_pose_all)(R, p, qp, q, st);
        sn = KR6G_FN(ik_pose)(R, p, qp, qn);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable, or a poison index outside it");
        }
        if (n != c->count[VI]) {
            ok = 0;
            sprintf(why, "returned %d, expected %d", n, c->count[VI]);
        }
        for (s = 0; s < 48; ++s) {
            if (!finite_d((double)q[s])) {
                ok = 0;
                sprintf(why, "q[%d] not finite", s);
            }
        }
        for (s = 0; s < 8 && c->mode == 0; ++s) {
            double qd[6], Rr[3][3], pr[3], res, rot, ang;
            if (st[s] != c->status[VI][s]) {
                ok = 0;
                sprintf(why, "solution %d: status %d, expected %d", s, st[s], c->status[VI][s]);
                continue;
            }
            if (st[s] < 0) {
                if (!equal_n(q + 6 * s, c->q_prev, 6)) {
                    ok = 0;
                    sprintf(why, "solution %d: E_UNREACHABLE but q != q_prev", s);
                }
                continue;
            }
            to_double(qd, q + 6 * s, 6);
            fk_ref_pose(qd, Rr, pr);
            res = dist_n(pr, c->p[VI], 3);
            rot = rot_distance(c->R[VI], Rr);
            if (res / c->pos_tol[VI][s] > worst_res) {
                worst_res = res / c->pos_tol[VI][s];
            }
            if (rot / c->rot_tol[VI][s] > worst_res) {
                worst_res = rot / c->rot_tol[VI][s];
            }
            if (!(res <= c->pos_tol[VI][s]) || !(rot <= c->rot_tol[VI][s])) {
                ok = 0;
                sprintf(why, "solution %d: FK residual %.3g m, %.3g rad > %.3g m, %.3g rad", s,
                        res, rot, c->pos_tol[VI][s], c->rot_tol[VI][s]);
            }
            if (c->ang_tol[VI][s] >= 0.0) {
                ang = dist_n(qd, c->q[VI][s], 6);
                if (ang / c->ang_tol[VI][s] > worst_ang) {
                    worst_ang = ang / c->ang_tol[VI][s];
                }
                if (!(ang <= c->ang_tol[VI][s])) {
                    ok = 0;
                    sprintf(why, "solution %d: |q - q_expected| = %.3g rad > %.3g rad", s, ang,
                            c->ang_tol[VI][s]);
                }
            }
        }
        if (c->mode != 0) {
            for (s = 0; s < 8; ++s) {
                if (st[s] != c->status[VI][s]) {
                    ok = 0;
                    sprintf(why, "solution %d: status %d, expected %d", s, st[s],
                            c->status[VI][s]);
                }
                for (j = 0; j < 6; ++j) {
                    double want = c->mode == 1 ? c->q_prev[j] : 0.0;
                    if (!((double)q[6 * s + j] == want)) {
                        ok = 0;
                        sprintf(why, "solution %d: q[%d] = %.17g, expected %.17g", s, j,
                                (double)q[6 * s + j], want);
                    }
                }
            }
        }
        /* the nearest solution: its status, and exactly ik_pose_all's angles of one of
         * the solutions of that posture (the bits of nearest); none (0): q == q_prev
         * (q == 0 for a non-finite q_prev) */
        if (sn != c->nearest_status[VI]) {
            ok = 0;
            sprintf(why, "ik_pose returned %d, expected %d", sn, c->nearest_status[VI]);
        }
        {
            int b, found = 0;
            for (b = 0; b < 8; ++b) {
                if ((c->nearest[VI] >> b) & 1) {
                    int same = 1;
                    for (j = 0; j < 6; ++j) {
                        same = same && (qn[j] == q[6 * b + j]);
                    }
                    found = found || same;
                }
            }
            if (c->nearest[VI] == 0) {
                found = 1;
                for (j = 0; j < 6; ++j) {
                    double want = c->mode == 2 ? 0.0 : c->q_prev[j];
                    found = found && ((double)qn[j] == want);
                }
            }
            if (!found) {
                ok = 0;
                sprintf(why, "ik_pose's q is none of the expected solutions (mask %d)",
                        c->nearest[VI]);
            }
        }
        result("ik_pose_all", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst residual/tol %.3g, angle/tol %.3g\n", "ik_pose_all",
           KR6G_N_POSE, worst_res, worst_ang);
#endif
}

static void check_pose_newton(void)
{
#ifdef KR6G_N_POSE_NEWTON
    int i, j;
    double worst_res = 0.0, worst_ang = 0.0;
    for (i = 0; i < KR6G_N_POSE_NEWTON; ++i) {
        const kr6g_pose_newton_case *c = &kr6g_pose_newton_cases[i];
        real pose[12], qi[NJ], q[NJ];
        double qd[NJ], Rr[3][3], pr[3], Rt[9], pt[3], res, rot, ang;
        int st, it = -1, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(pose, c->pose[VI], 12) & load(qi, c->q_init, NJ);
        exact &= poison(c->poison, 1, pose, 12) & poison(c->poison, 2, qi, NJ);
        fill_nan(q, NJ);
        st = KR6G_FN(ik_pose_newton)(pose, qi, (real)c->tol_p[VI], (real)c->tol_r[VI],
                                     c->max_iter, q, &it);
        to_double(qd, q, NJ);
        if (!exact || (double)(real)c->tol_p[VI] != c->tol_p[VI] ||
            (double)(real)c->tol_r[VI] != c->tol_r[VI]) {
            ok = 0;
            sprintf(why, "golden input not exactly representable, or a poison index outside it");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d", st, c->status[VI]);
        }
        if (!finite_n(qd, NJ)) {
            ok = 0;
            sprintf(why, "q not finite");
        }
        if (c->mode == 0) {
            for (j = 0; j < 3; ++j) {
                Rt[3 * j] = c->pose[VI][4 * j];
                Rt[3 * j + 1] = c->pose[VI][4 * j + 1];
                Rt[3 * j + 2] = c->pose[VI][4 * j + 2];
                pt[j] = c->pose[VI][4 * j + 3];
            }
            fk_ref_pose(qd, Rr, pr);
            res = dist_n(pr, pt, 3);
            rot = rot_distance(Rt, Rr);
            ang = dist_n(qd, c->q, NJ);
            if (res / c->pos_tol[VI] > worst_res) {
                worst_res = res / c->pos_tol[VI];
            }
            if (rot / c->rot_tol[VI] > worst_res) {
                worst_res = rot / c->rot_tol[VI];
            }
            if (ang / c->ang_tol[VI] > worst_ang) {
                worst_ang = ang / c->ang_tol[VI];
            }
            if (!(res <= c->pos_tol[VI]) || !(rot <= c->rot_tol[VI])) {
                ok = 0;
                sprintf(why, "FK residual %.3g m, %.3g rad > %.3g m, %.3g rad", res, rot,
                        c->pos_tol[VI], c->rot_tol[VI]);
            }
            if (!(ang <= c->ang_tol[VI])) {
                ok = 0;
                sprintf(why, "|q - q_true| = %.3g rad > %.3g rad", ang, c->ang_tol[VI]);
            }
            if (it < 1 || it > c->max_iter) {
                ok = 0;
                sprintf(why, "iterations %d outside 1..%d", it, c->max_iter);
            }
        }
        if (c->mode == 1 && (it < 0 || it > c->max_iter)) {
            ok = 0;
            sprintf(why, "iterations %d outside 0..%d", it, c->max_iter);
        }
        if (c->mode == 2 && (!equal_n(q, c->q_init, NJ) || it != 0)) {
            ok = 0;
            sprintf(why, "q != q_init or iterations %d != 0", it);
        }
        if (c->mode == 3 && (!zero_n(qd, NJ) || it != 0)) {
            ok = 0;
            sprintf(why, "q != 0 or iterations %d != 0 with a non-finite q_init", it);
        }
        result("ik_pose_newton", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst residual/tol %.3g, angle/tol %.3g\n", "ik_pose_newton",
           KR6G_N_POSE_NEWTON, worst_res, worst_ang);
#endif
}

static void check_newton(void)
{
    int i;
    double worst_res = 0.0, worst_ang = 0.0;
    for (i = 0; i < KR6G_N_NEWTON; ++i) {
        const kr6g_newton_case *c = &kr6g_newton_cases[i];
        real t[KR6G_SIZE_ik_newton_target], q0[KR6G_SIZE_ik_newton_q_init];
        real q[KR6G_SIZE_ik_newton_q], qn[KR6G_SIZE_ik_newton_q], tol;
        double qd[KR6G_SIZE_ik_newton_q], res, ang;
        int st, stn, it = -1, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(t, c->target[VI], KR6G_SIZE_ik_newton_target) &
                load(q0, c->q_init, KR6G_SIZE_ik_newton_q_init) & load(&tol, &c->tol[VI], 1);
        exact &= poison(c->poison, 1, t, KR6G_SIZE_ik_newton_target) &
                 poison(c->poison, 2, q0, KR6G_SIZE_ik_newton_q_init);
        fill_nan(q, KR6G_SIZE_ik_newton_q);
        st = KR6G_FN(ik_newton)(t, q0, tol, c->max_iter, q, &it);
        to_double(qd, q, KR6G_SIZE_ik_newton_q);
        /* iterations may be NULL: the same status and q, the count not written */
        fill_nan(qn, KR6G_SIZE_ik_newton_q);
        stn = KR6G_FN(ik_newton)(t, q0, tol, c->max_iter, qn, NULL);
        if (stn != st || !equal_n(qn, qd, KR6G_SIZE_ik_newton_q)) {
            ok = 0;
            sprintf(why, "with iterations = NULL: status %d and another q", stn);
        }
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable, or a poison index outside it");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d (after %d iterations)", st, c->status[VI], it);
        }
        if (!finite_n(qd, KR6G_SIZE_ik_newton_q)) {
            ok = 0;
            sprintf(why, "q not finite");
        }
        if (c->mode == 0 || c->mode == 4) {
            res = fk_residual(q, c->target[VI]);
            if (res / c->res_tol[VI] > worst_res) {
                worst_res = res / c->res_tol[VI];
            }
            if (it < 1 || it > c->max_iter) {
                ok = 0;
                sprintf(why, "%d iterations", it);
            }
            if (!(res <= c->res_tol[VI])) {
                ok = 0;
                sprintf(why, "FK residual %.3g m > %.3g m", res, c->res_tol[VI]);
            }
            if (c->mode == 0) {
                /* the solution is locally unique: the angles too */
                ang = dist_n(qd, c->q[VI], KR6G_SIZE_ik_newton_q);
                if (ang / c->ang_tol[VI] > worst_ang) {
                    worst_ang = ang / c->ang_tol[VI];
                }
                if (!(ang <= c->ang_tol[VI])) {
                    ok = 0;
                    sprintf(why, "|q - q_expected| = %.3g > %.3g", ang, c->ang_tol[VI]);
                }
            }
        } else if (c->mode == 1) {
            res = fk_residual(q, c->target[VI]);
            if (it != c->max_iter) {
                ok = 0;
                sprintf(why, "%d iterations, expected %d", it, c->max_iter);
            }
            if (!(res >= c->res_min)) {
                ok = 0;
                sprintf(why, "residual %.3g m below the distance to the workspace %.3g m", res,
                        c->res_min);
            }
        } else if (c->mode == 2) {
            if (it != 0 || !equal_n(q, c->q_init, KR6G_SIZE_ik_newton_q)) {
                ok = 0;
                sprintf(why, "q != q_init or iterations %d != 0", it);
            }
        } else if (it != 0 || !zero_n(qd, KR6G_SIZE_ik_newton_q)) {
            ok = 0;
            sprintf(why, "iterations %d != 0 or q != 0 with a non-finite q_init", it);
        }
        result("ik_newton", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst residual/tol %.3g, angle/tol %.3g\n", "ik_newton",
           KR6G_N_NEWTON, worst_res, worst_ang);
}

static void check_fd(void)
{
    int i, k;
    double worst = 0.0;
    for (i = 0; i < KR6G_N_FD; ++i) {
        const kr6g_fd_case *c = &kr6g_fd_cases[i];
        real q[KR6G_SIZE_forward_dynamics_q], qd[KR6G_SIZE_forward_dynamics_qd];
        real tau[KR6G_SIZE_forward_dynamics_tau], qdd[KR6G_SIZE_forward_dynamics_qdd];
        int st, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(q, c->q, KR6G_SIZE_forward_dynamics_q) &
                load(qd, c->qd, KR6G_SIZE_forward_dynamics_qd) &
                load(tau, c->tau, KR6G_SIZE_forward_dynamics_tau);
        exact &= poison(c->poison, 1, q, KR6G_SIZE_forward_dynamics_q) &
                 poison(c->poison, 2, qd, KR6G_SIZE_forward_dynamics_qd) &
                 poison(c->poison, 3, tau, KR6G_SIZE_forward_dynamics_tau);
        fill_nan(qdd, KR6G_SIZE_forward_dynamics_qdd);
        st = KR6G_FN(forward_dynamics)(q, qd, tau, qdd);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable, or a poison index outside it");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d", st, c->status[VI]);
        }
        for (k = 0; k < KR6G_SIZE_forward_dynamics_qdd; ++k) {
            double got = (double)qdd[k], err = fabs(got - c->qdd[k]), t = c->tol[VI][k];
            if (!finite_d(got)) {
                ok = 0;
                sprintf(why, "qdd[%d] not finite", k);
            } else if (c->mode == 0) {
                if (t > 0.0 && err / t > worst) {
                    worst = err / t;
                }
                if (!(err <= t)) {
                    ok = 0;
                    sprintf(why, "qdd[%d] = %.17g, expected %.17g, |err| %.3g > tol %.3g", k, got,
                            c->qdd[k], err, t);
                }
            } else if (got != 0.0) {
                ok = 0;
                sprintf(why, "qdd[%d] = %g, expected 0", k, got);
            }
        }
        result("forward_dynamics", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst err/tol %.3g\n", "forward_dynamics", KR6G_N_FD, worst);
}

static void check_jv(void)
{
    int i, k;
    double worst = 0.0;
    for (i = 0; i < KR6G_N_JV; ++i) {
        const kr6g_jv_case *c = &kr6g_jv_cases[i];
        real q[KR6G_SIZE_joint_velocity_q], v[KR6G_SIZE_joint_velocity_v];
        real qd[KR6G_SIZE_joint_velocity_qd];
        double qdd[KR6G_SIZE_joint_velocity_qd];
        int st, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(q, c->q, KR6G_SIZE_joint_velocity_q) &
                load(v, c->v, KR6G_SIZE_joint_velocity_v);
        exact &= poison(c->poison, 1, q, KR6G_SIZE_joint_velocity_q) &
                 poison(c->poison, 2, v, KR6G_SIZE_joint_velocity_v);
        fill_nan(qd, KR6G_SIZE_joint_velocity_qd);
        st = KR6G_FN(joint_velocity)(q, v, qd);
        to_double(qdd, qd, KR6G_SIZE_joint_velocity_qd);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable, or a poison index outside it");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d", st, c->status[VI]);
        }
        if (!finite_n(qdd, KR6G_SIZE_joint_velocity_qd)) {
            ok = 0;
            sprintf(why, "qd not finite");
        } else if (c->mode == 0) {
            for (k = 0; k < KR6G_SIZE_joint_velocity_qd; ++k) {
                double err = fabs(qdd[k] - c->qd[k]), t = c->tol[VI][k];
                if (t > 0.0 && err / t > worst) {
                    worst = err / t;
                }
                if (!(err <= t)) {
                    ok = 0;
                    sprintf(why, "qd[%d] = %.17g, expected %.17g, |err| %.3g > tol %.3g", k,
                            qdd[k], c->qd[k], err, t);
                }
            }
        } else if (c->mode == 1) {
            if (!(norm_n(qdd, KR6G_SIZE_joint_velocity_qd) <= c->norm_max)) {
                ok = 0;
                sprintf(why, "|qd| = %.3g > %.3g", norm_n(qdd, KR6G_SIZE_joint_velocity_qd),
                        c->norm_max);
            }
        } else if (!zero_n(qdd, KR6G_SIZE_joint_velocity_qd)) {
            ok = 0;
            sprintf(why, "qd != 0");
        }
        result("joint_velocity", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst err/tol %.3g\n", "joint_velocity", KR6G_N_JV, worst);
}

int main(int argc, char **argv)
{
    verbose = argc > 1 && argv[1][0] == '-' && argv[1][1] == 'v';
    printf("%s c_tests: variant %s, %d joints, %d expression vectors per kernel\n", KR6G_PREFIX,
           VNAME, NJ, KR6G_N);
    check_status_codes();
    check_chain_table();
#define RUN_EXPR(name, nin, nout) \
    check_expr(#name, wrap_##name, nout, &kr6g_##name##_out[0][0], &kr6g_##name##_tol[VI][0][0]);
    KR6G_EXPR_KERNELS(RUN_EXPR)
    KR6G_PAYLOAD_KERNELS(RUN_EXPR)
#undef RUN_EXPR
    check_ik();
    check_pose();
    check_pose_newton();
    check_newton();
    check_fd();
    check_jv();
    printf("%d passed, %d failed\n", n_passed, n_failed);
    return n_failed == 0 ? 0 : 1;
}
