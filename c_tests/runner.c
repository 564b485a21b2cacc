/* Pure-C test runner of the generated kernels against the golden vectors.
 *
 * Built once per variant against generated/<variant>/ (the kernels) and
 * generated/golden/ (kr6gen/golden.py): f64 as C89, f32 as C99 with
 * -DKR6G_F32. No Python, no allocation; runs on a host and, through
 * semihosting, on a Cortex-M4F under qemu. Every golden vector is one test;
 * it passes when every status, every output (finite, within its tolerance)
 * and every stated property holds. The last line printed is exactly
 * "N passed, N failed"; the exit status is non-zero on any failure.
 *
 * The runner itself computes FK residuals and comparisons in double (in the
 * f32 build too): only the kernel object is held to single precision.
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

static int n_passed = 0;
static int n_failed = 0;
static int verbose = 0;

/* ---------------------------------------------------------------------- */
/* small helpers                                                          */

static int finite_d(double x)
{
    return (x == x) && (x - x == 0.0);
}

static real nonfinite(int kind)
{
    volatile double big = HUGE_VAL;
    double v = kind == 1 ? big - big : (kind == 2 ? big : -big);
    return (real)v;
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

static void poison(const int p[3], int arg, real *a)
{
    if (p[0] == arg) {
        a[p[1]] = nonfinite(p[2]);
    }
}

static double norm3(const double a[3])
{
    return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

static void to_double(double *dst, const real *src, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        dst[i] = (double)src[i];
    }
}

#if defined(KR6G_N_IK) || defined(KR6G_N_NEWTON)
/* Eq. (10) in double: the wrist centre of joint angles q [m]. */
static void fk_ref(const double q[3], double p[3])
{
    double t1 = q[1] + KR6G_ALPHA, t2 = q[2] + KR6G_BETA;
    double r = KR6G_L2 + KR6G_L3 * cos(t1) + KR6G_L4 * cos(t1 + t2);
    p[0] = r * cos(q[0]);
    p[1] = r * sin(q[0]);
    p[2] = KR6G_L1 + KR6G_L3 * sin(t1) + KR6G_L4 * sin(t1 + t2);
}

static double fk_residual(const real q[3], const double target[3])
{
    double qq[3], p[3], d[3];
    to_double(qq, q, 3);
    fk_ref(qq, p);
    d[0] = p[0] - target[0];
    d[1] = p[1] - target[1];
    d[2] = p[2] - target[2];
    return norm3(d);
}
#endif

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
/* expression kernels                                                     */

typedef void (*expr_fn)(const real *q, const real *qd, const real *qdd, real *out);

#define CALL_1(name) KR6G_FN(name)(q, o)
#define CALL_2(name) KR6G_FN(name)(q, qd, o)
#define CALL_3(name) KR6G_FN(name)(q, qd, qdd, o)

/* Exact-size local arrays (so the sanitizers see any access out of bounds);
 * outputs pre-filled with NaN, so an output the kernel does not write fails. */
#define DEFINE_WRAP(name, nin, nout)                                           \
    static void wrap_##name(const real *iq, const real *iqd, const real *iqdd, \
                            real *out)                                         \
    {                                                                          \
        real q[3], qd[3], qdd[3], o[nout];                                     \
        int i;                                                                 \
        for (i = 0; i < 3; ++i) {                                              \
            q[i] = iq[i];                                                      \
            qd[i] = iqd[i];                                                    \
            qdd[i] = iqdd[i];                                                  \
        }                                                                      \
        for (i = 0; i < nout; ++i) {                                           \
            o[i] = nonfinite(1);                                               \
        }                                                                      \
        CALL_##nin(name);                                                      \
        (void)qd;                                                              \
        (void)qdd;                                                             \
        for (i = 0; i < nout; ++i) {                                           \
            out[i] = o[i];                                                     \
        }                                                                      \
    }
KR6G_EXPR_KERNELS(DEFINE_WRAP)

static void check_expr(const char *name, expr_fn f, int nout, const double *expected,
                       const double *tol)
{
    int i, k, worst_i = 0, worst_k = 0;
    double worst = 0.0;
    for (i = 0; i < KR6G_N; ++i) {
        real q[3], qd[3], qdd[3], out[KR6G_MAX_OUT];
        int ok = 1, exact;
        char why[160];
        why[0] = '\0';
        exact = load(q, kr6g_q[i], 3) & load(qd, kr6g_qd[i], 3) & load(qdd, kr6g_qdd[i], 3);
        f(q, qd, qdd, out);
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
    int i, k;
    double worst_res = 0.0, worst_ang = 0.0;
    for (i = 0; i < KR6G_N_IK; ++i) {
        const kr6g_ik_case *c = &kr6g_ik_cases[i];
        real p[3], qp[3], q[3];
        double qd[3], d[3], res, ang;
        int st, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(p, c->p[VI], 3) & load(qp, c->q_prev, 3);
        poison(c->poison, 1, p);
        poison(c->poison, 2, qp);
        for (k = 0; k < 3; ++k) {
            q[k] = nonfinite(1);
        }
        st = KR6G_FN(ik)(p, qp, c->branch, q);
        to_double(qd, q, 3);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d", st, c->status[VI]);
        }
        if (!(finite_d(qd[0]) && finite_d(qd[1]) && finite_d(qd[2]))) {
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
            d[0] = c->mode == 3 ? 0.0 : qd[0] - c->q[0];
            d[1] = qd[1] - c->q[1];
            d[2] = qd[2] - c->q[2];
            ang = norm3(d);
            if (ang / c->ang_tol[VI] > worst_ang) {
                worst_ang = ang / c->ang_tol[VI];
            }
            if (!(ang <= c->ang_tol[VI])) {
                ok = 0;
                sprintf(why, "|q - q_expected| = %.3g rad > %.3g rad", ang, c->ang_tol[VI]);
            }
        }
        if (c->mode == 2 && !((double)q[0] == c->q_prev[0] && (double)q[1] == c->q_prev[1] &&
                              (double)q[2] == c->q_prev[2])) {
            ok = 0;
            sprintf(why, "q != q_prev");
        }
        if (c->mode == 3 && !((double)q[0] == c->q_prev[0])) {
            ok = 0;
            sprintf(why, "q[0] = %.17g != q_prev[0]", qd[0]);
        }
        if (c->mode == 4 && !(qd[0] == 0.0 && qd[1] == 0.0 && qd[2] == 0.0)) {
            ok = 0;
            sprintf(why, "q != 0 with a non-finite q_prev");
        }
        result("ik", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst residual/tol %.3g, angle/tol %.3g\n", "ik", KR6G_N_IK,
           worst_res, worst_ang);
#endif
}

static void check_newton(void)
{
#ifdef KR6G_N_NEWTON
    int i;
    double worst_res = 0.0, worst_ang = 0.0;
    for (i = 0; i < KR6G_N_NEWTON; ++i) {
        const kr6g_newton_case *c = &kr6g_newton_cases[i];
        real t[3], q0[3], q[3], tol;
        double qd[3], d[3], res, ang;
        int st, it = -1, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(t, c->target, 3) & load(q0, c->q_init, 3) & load(&tol, &c->tol[VI], 1);
        poison(c->poison, 1, t);
        poison(c->poison, 2, q0);
        q[0] = q[1] = q[2] = nonfinite(1);
        st = KR6G_FN(ik_newton)(t, q0, tol, c->max_iter, q, &it);
        to_double(qd, q, 3);
        {
            /* iterations may be NULL: the same status and q, the count not written */
            real qn[3];
            int stn;
            qn[0] = qn[1] = qn[2] = nonfinite(1);
            stn = KR6G_FN(ik_newton)(t, q0, tol, c->max_iter, qn, NULL);
            if (stn != st || !(qn[0] == q[0] && qn[1] == q[1] && qn[2] == q[2])) {
                ok = 0;
                sprintf(why, "with iterations = NULL: status %d, q (%.17g, %.17g, %.17g)", stn,
                        (double)qn[0], (double)qn[1], (double)qn[2]);
            }
        }
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d (after %d iterations)", st, c->status[VI], it);
        }
        if (!(finite_d(qd[0]) && finite_d(qd[1]) && finite_d(qd[2]))) {
            ok = 0;
            sprintf(why, "q not finite");
        }
        if (c->mode == 0) {
            res = fk_residual(q, c->target);
            d[0] = qd[0] - c->q[0];
            d[1] = qd[1] - c->q[1];
            d[2] = qd[2] - c->q[2];
            ang = norm3(d);
            if (res / c->res_tol[VI] > worst_res) {
                worst_res = res / c->res_tol[VI];
            }
            if (ang / c->ang_tol[VI] > worst_ang) {
                worst_ang = ang / c->ang_tol[VI];
            }
            if (it < 1 || it > c->max_iter) {
                ok = 0;
                sprintf(why, "%d iterations", it);
            }
            if (!(res <= c->res_tol[VI])) {
                ok = 0;
                sprintf(why, "FK residual %.3g m > %.3g m", res, c->res_tol[VI]);
            }
            if (!(ang <= c->ang_tol[VI])) {
                ok = 0;
                sprintf(why, "|q - q_expected| = %.3g rad > %.3g rad", ang, c->ang_tol[VI]);
            }
        } else if (c->mode == 1) {
            res = fk_residual(q, c->target);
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
            if (it != 0 || !((double)q[0] == c->q_init[0] && (double)q[1] == c->q_init[1] &&
                             (double)q[2] == c->q_init[2])) {
                ok = 0;
                sprintf(why, "q != q_init or iterations %d != 0", it);
            }
        } else if (it != 0 || !(qd[0] == 0.0 && qd[1] == 0.0 && qd[2] == 0.0)) {
            ok = 0;
            sprintf(why, "iterations %d != 0 or q != 0 with a non-finite q_init", it);
        }
        result("ik_newton", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst residual/tol %.3g, angle/tol %.3g\n", "ik_newton",
           KR6G_N_NEWTON, worst_res, worst_ang);
#endif
}

static void check_fd(void)
{
    int i, k;
    double worst = 0.0;
    for (i = 0; i < KR6G_N_FD; ++i) {
        const kr6g_fd_case *c = &kr6g_fd_cases[i];
        real q[3], qd[3], tau[3], qdd[3];
        int st, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(q, c->q, 3) & load(qd, c->qd, 3) & load(tau, c->tau, 3);
        poison(c->poison, 1, q);
        poison(c->poison, 2, qd);
        poison(c->poison, 3, tau);
        qdd[0] = qdd[1] = qdd[2] = nonfinite(1);
        st = KR6G_FN(forward_dynamics)(q, qd, tau, qdd);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d", st, c->status[VI]);
        }
        for (k = 0; k < 3; ++k) {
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
        real q[3], v[3], qd[3];
        double qdd[3];
        int st, ok = 1, exact;
        char why[200];
        why[0] = '\0';
        exact = load(q, c->q, 3) & load(v, c->v, 3);
        poison(c->poison, 1, q);
        poison(c->poison, 2, v);
        qd[0] = qd[1] = qd[2] = nonfinite(1);
        st = KR6G_FN(joint_velocity)(q, v, qd);
        to_double(qdd, qd, 3);
        if (!exact) {
            ok = 0;
            sprintf(why, "golden input not exactly representable");
        }
        if (st != c->status[VI]) {
            ok = 0;
            sprintf(why, "status %d, expected %d", st, c->status[VI]);
        }
        if (!(finite_d(qdd[0]) && finite_d(qdd[1]) && finite_d(qdd[2]))) {
            ok = 0;
            sprintf(why, "qd not finite");
        } else if (c->mode == 0) {
            for (k = 0; k < 3; ++k) {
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
            if (!(norm3(qdd) <= c->norm_max)) {
                ok = 0;
                sprintf(why, "|qd| = %.3g > %.3g", norm3(qdd), c->norm_max);
            }
        } else if (!(qdd[0] == 0.0 && qdd[1] == 0.0 && qdd[2] == 0.0)) {
            ok = 0;
            sprintf(why, "qd != 0");
        }
        result("joint_velocity", i, c->what, ok, why);
    }
    printf("%-18s %3d cases    worst err/tol %.3g\n", "joint_velocity", KR6G_N_JV, worst);
}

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
           "kr6.h and kr6_golden.h disagree");
}

int main(int argc, char **argv)
{
    verbose = argc > 1 && argv[1][0] == '-' && argv[1][1] == 'v';
    printf("%s c_tests: variant %s, %d expression vectors per kernel\n", KR6G_PREFIX, VNAME,
           KR6G_N);
    check_status_codes();
#define RUN_EXPR(name, nin, nout) \
    check_expr(#name, wrap_##name, nout, &kr6g_##name##_out[0][0], &kr6g_##name##_tol[VI][0][0]);
    KR6G_EXPR_KERNELS(RUN_EXPR)
#undef RUN_EXPR
    check_ik();
    check_newton();
    check_fd();
    check_jv();
    printf("%d passed, %d failed\n", n_passed, n_failed);
    return n_failed == 0 ? 0 : 1;
}
