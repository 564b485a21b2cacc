/* The fixed-point variant against the golden vectors (C99, no Python).
 *
 * The golden header (<prefix>_golden.h, kr6gen/golden.py) holds, for any arm,
 * inputs and the high-precision reference of every kernel's exact function at
 * them: the values of the model itself, not of any variant's code. The fixed
 * header (<prefix>.h of the fixed variant) states, for every output of every
 * kernel it has, a sound bound KR6X_<KERNEL>_<OUT><i>_ERR (units of the output's
 * Q format) on |result - exact| over its domain, at exactly represented inputs.
 * Where a golden case's inputs are exactly numbers of the fixed input formats
 * (the golden inputs are float32 values: most are multiples of 2^-29) and lie in
 * the declared domain, the fixed kernel sees the very inputs the reference was
 * computed at, so
 *
 *     |result 2^-f - expected| <= ERR_i 2^-f + 2^-53 |expected| + 2^-1074
 *
 * must hold: the bound, the rounding of the printed reference to a double (and
 * of a subnormal), the factor 1 + 2^-50 the subtraction's and this sum's own
 * roundings (a few units of 2^-53, relative). The status must be KR6X_OK.
 * Cases with an input off the fixed grid or outside the domain are skipped and
 * counted (a case near a limit may round outside it in float32).
 *
 * Checked: every expression kernel the fixed header announces (KR6X_HAS_...),
 * over the golden expression vectors; forward_dynamics over the round trips
 * tau = ID(q, qd, qdd) (the reference: the exact solve of D qdd = tau - h - c);
 * joint_velocity over the regular cases (the reference: the exact regular
 * solution), where the fixed kernel returns without DAMPED (its bound is the
 * regular branch's; a DAMPED return there is counted as skipped: the fixed
 * regularity test, computed, may differ from the double one near its threshold).
 *
 * Prints one line per kernel (passed, failed, skipped, the worst |error| / bound)
 * and ends with exactly "N passed, N failed"; exits non-zero on any failure;
 * -v lists every failing output.
 */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "kr6.h"
#include "fx_arrays.h"
#ifndef KR6G_GOLDEN_INCLUDE
#define KR6G_GOLDEN_INCLUDE "kr6_golden.h"
#endif
#include KR6G_GOLDEN_INCLUDE

#define NJ FX_Q_MIN_N
#if NJ != KR6G_NJ
#error "golden_fixed.c: the fixed header and the golden header are of different arms"
#endif

static long n_pass, n_fail;
static int verbose;

typedef struct {
    const char *name;
    long pass, fail, skip;
    double worst;
} tally;

/* x (a double) as the int32 n = x 2^f when that is an integer in [lo, hi] (x 2^f is
 * exact: a power-of-two scale of a double far from the overflow and subnormal
 * ranges); else 0 */
static int on_grid(double x, int f, int32_t lo, int32_t hi, int32_t *n)
{
    double y = x * (double)((int64_t)1 << f);
    int32_t k;
    if (!(y >= (double)lo && y <= (double)hi)) {
        return 0;
    }
    k = (int32_t)y;
    if ((double)k != y) {
        return 0;
    }
    *n = k;
    return 1;
}

static int grid(const double *x, int n, int f, const int32_t *lo, const int32_t *hi, int32_t *out)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!on_grid(x[i], f, lo[i], hi[i], &out[i])) {
            return 0;
        }
    }
    return 1;
}

static double mag(double x)
{
    return x < 0 ? -x : x;
}

/* one case: the status, then every output within its bound of the reference */
static void compare(tally *t, int s, int st, const int32_t *out, int f, const int32_t *err,
                    const double *expected, int n)
{
    double scale = 1.0 / (double)((int64_t)1 << f);
    int i, bad = st != KR6X_OK;
    if (bad && verbose) {
        printf("FAIL %s[%d]: status %d, expected KR6X_OK\n", t->name, s, st);
    }
    for (i = 0; i < n; ++i) {
        double d = mag((double)out[i] * scale - expected[i]);
        double bound = ((double)err[i] * scale + 1.1102230246251565e-16 * mag(expected[i]) +
                        4.9406564584124654e-324) * (1.0 + 8.8817841970012523e-16);
        if (d > bound) {
            bad = 1;
            if (verbose) {
                printf("FAIL %s[%d] output %d: %.17g, expected %.17g, |error| %.3g > bound %.3g\n",
                       t->name, s, i, (double)out[i] * scale, expected[i], d, bound);
            }
        }
        if (d / bound > t->worst) {
            t->worst = d / bound;
        }
    }
    if (bad) {
        t->fail++;
        n_fail++;
    } else {
        t->pass++;
        n_pass++;
    }
}

static void report(const tally *t)
{
    printf("%-20s %3ld passed, %ld failed, %2ld skipped (inputs off the fixed grid or outside "
           "the domain%s), worst |error| / bound %.3g\n", t->name, t->pass, t->fail, t->skip,
           strcmp(t->name, "joint_velocity") == 0 ? ", or DAMPED" : "", t->worst);
}

typedef int (*kernel_q)(const int32_t *, int32_t *);
typedef int (*kernel_q_qd)(const int32_t *, const int32_t *, int32_t *);
typedef int (*kernel_q_qd_qdd)(const int32_t *, const int32_t *, const int32_t *, int32_t *);

static const int32_t qlo[NJ] = FX_Q_MIN, qhi[NJ] = FX_Q_MAX;
#ifdef KR6X_QD_FRAC
static const int32_t vlo[NJ] = FX_QD_MIN, vhi[NJ] = FX_QD_MAX;
#endif
#ifdef KR6X_QDD_FRAC
static const int32_t alo[NJ] = FX_QDD_MIN, ahi[NJ] = FX_QDD_MAX;
#endif

/* an expression kernel over the golden vectors: nin of (q, qd, qdd), n outputs of
 * format f, expected[s * n + i] */
static void expr(const char *name, int nin, void (*call)(void), int f, const int32_t *err,
                 const double *expected, int n)
{
    tally t = {0, 0, 0, 0, 0.0};
    int32_t out[KR6G_MAX_OUT], q[NJ], qd[NJ], qdd[NJ];
    int s, st;
    t.name = name;
    for (s = 0; s < KR6G_N; ++s) {
        int ok = grid(kr6g_q[s], NJ, KR6X_Q_FRAC, qlo, qhi, q);
#ifdef KR6X_QD_FRAC
        ok = ok && (nin < 2 || grid(kr6g_qd[s], NJ, KR6X_QD_FRAC, vlo, vhi, qd));
#endif
#ifdef KR6X_QDD_FRAC
        ok = ok && (nin < 3 || grid(kr6g_qdd[s], NJ, KR6X_QDD_FRAC, alo, ahi, qdd));
#endif
        if (!ok) {
            t.skip++;
            continue;
        }
        if (nin == 1) {
            st = ((kernel_q)call)(q, out);
        } else if (nin == 2) {
            st = ((kernel_q_qd)call)(q, qd, out);
        } else {
            st = ((kernel_q_qd_qdd)call)(q, qd, qdd, out);
        }
        compare(&t, s, st, out, f, err, expected + (size_t)s * (size_t)n, n);
    }
    report(&t);
}

/* a kernel as the generic pointer expr() takes (a conversion between function
 * pointer types, converted back to the kernel's own type before the call) */
#define FN(k) ((void (*)(void))(k))

int main(int argc, char **argv)
{
    verbose = argc > 1 && strcmp(argv[1], "-v") == 0;
    printf("%s c_tests: variant fixed, %d joints, against the golden vectors\n", KR6G_PREFIX, NJ);
#ifdef KR6X_HAS_FK_POSE
    {
        static const int32_t e[] = FX_FK_POSE_T_ERR;
        expr("fk_pose", 1, FN(kr6x_fk_pose), KR6X_FK_POSE_T_FRAC, e, &kr6g_fk_pose_out[0][0], 12);
    }
#endif
#ifdef KR6X_HAS_FK_POSITION
    {
        static const int32_t e[] = FX_FK_POSITION_P_ERR;
        expr("fk_position", 1, FN(kr6x_fk_position), KR6X_FK_POSITION_P_FRAC, e,
             &kr6g_fk_position_out[0][0], 3);
    }
#endif
#ifdef KR6X_HAS_JACOBIAN
    {
        static const int32_t e[] = FX_JACOBIAN_J_ERR;
        expr("jacobian", 1, FN(kr6x_jacobian), KR6X_JACOBIAN_J_FRAC, e, &kr6g_jacobian_out[0][0],
             3 * NJ);
    }
#endif
#ifdef KR6X_HAS_GEOMETRIC_JACOBIAN
    {
        static const int32_t e[] = FX_GEOMETRIC_JACOBIAN_J_ERR;
        expr("geometric_jacobian", 1, FN(kr6x_geometric_jacobian), KR6X_GEOMETRIC_JACOBIAN_J_FRAC, e,
             &kr6g_geometric_jacobian_out[0][0], 6 * NJ);
    }
#endif
#ifdef KR6X_HAS_MASS_MATRIX
    {
        static const int32_t e[] = FX_MASS_MATRIX_D_ERR;
        expr("mass_matrix", 1, FN(kr6x_mass_matrix), KR6X_MASS_MATRIX_D_FRAC, e,
             &kr6g_mass_matrix_out[0][0], NJ * NJ);
    }
#endif
#ifdef KR6X_HAS_CORIOLIS_MATRICES
    {
        static const int32_t e[] = FX_CORIOLIS_MATRICES_H_ERR;
        expr("coriolis_matrices", 1, FN(kr6x_coriolis_matrices), KR6X_CORIOLIS_MATRICES_H_FRAC, e,
             &kr6g_coriolis_matrices_out[0][0], NJ * NJ * NJ);
    }
#endif
#ifdef KR6X_HAS_CORIOLIS
    {
        static const int32_t e[] = FX_CORIOLIS_H_ERR;
        expr("coriolis", 2, FN(kr6x_coriolis), KR6X_CORIOLIS_H_FRAC, e, &kr6g_coriolis_out[0][0], NJ);
    }
#endif
#ifdef KR6X_HAS_GRAVITY
    {
        static const int32_t e[] = FX_GRAVITY_C_ERR;
        expr("gravity", 1, FN(kr6x_gravity), KR6X_GRAVITY_C_FRAC, e, &kr6g_gravity_out[0][0], NJ);
    }
#endif
#ifdef KR6X_HAS_INVERSE_DYNAMICS
    {
        static const int32_t e[] = FX_INVERSE_DYNAMICS_TAU_ERR;
        expr("inverse_dynamics", 3, FN(kr6x_inverse_dynamics), KR6X_INVERSE_DYNAMICS_TAU_FRAC, e,
             &kr6g_inverse_dynamics_out[0][0], NJ);
    }
#endif
#ifdef KR6X_HAS_ENERGY
    {
        static const int32_t e[] = FX_ENERGY_E_ERR;
        expr("energy", 2, FN(kr6x_energy), KR6X_ENERGY_E_FRAC, e, &kr6g_energy_out[0][0], 2);
    }
#endif
#ifdef KR6X_HAS_BASE_REGRESSOR
    {
        static const int32_t e[] = FX_BASE_REGRESSOR_YB_ERR;
        expr("base_regressor", 3, FN(kr6x_base_regressor), KR6X_BASE_REGRESSOR_YB_FRAC, e,
             &kr6g_base_regressor_out[0][0], FX_BASE_REGRESSOR_YB_ERR_N);
    }
#endif
#ifdef KR6X_HAS_FORWARD_DYNAMICS
    { /* the round trips (mode 0); the non-finite inputs (mode 1) have no fixed form */
        static const int32_t e[] = FX_FORWARD_DYNAMICS_QDD_ERR;
        static const int32_t tlo[NJ] = FX_TAU_MIN, thi[NJ] = FX_TAU_MAX;
        tally t = {"forward_dynamics", 0, 0, 0, 0.0};
        int32_t q[NJ], qd[NJ], tau[NJ], out[NJ];
        int s;
        for (s = 0; s < KR6G_N_FD; ++s) {
            const kr6g_fd_case *c = &kr6g_fd_cases[s];
            if (c->mode != 0) {
                continue;
            }
            if (!grid(c->q, NJ, KR6X_Q_FRAC, qlo, qhi, q) ||
                !grid(c->qd, NJ, KR6X_QD_FRAC, vlo, vhi, qd) ||
                !grid(c->tau, NJ, KR6X_TAU_FRAC, tlo, thi, tau)) {
                t.skip++;
                continue;
            }
            compare(&t, s, kr6x_forward_dynamics(q, qd, tau, out), out,
                    KR6X_FORWARD_DYNAMICS_QDD_FRAC, e, c->qdd, NJ);
        }
        report(&t);
    }
#endif
#ifdef KR6X_HAS_JOINT_VELOCITY
    { /* the regular cases (status 0 in double, mode 0) */
        static const int32_t e[] = FX_JOINT_VELOCITY_QD_ERR;
        static const int32_t wlo[3] = FX_V_MIN, whi[3] = FX_V_MAX;
        tally t = {"joint_velocity", 0, 0, 0, 0.0};
        int32_t q[NJ], v[3], out[NJ];
        int s, st;
        for (s = 0; s < KR6G_N_JV; ++s) {
            const kr6g_jv_case *c = &kr6g_jv_cases[s];
            if (c->mode != 0 || c->status[0] != 0) {
                continue;
            }
            if (!grid(c->q, NJ, KR6X_Q_FRAC, qlo, qhi, q) || !grid(c->v, 3, KR6X_V_FRAC, wlo, whi, v)) {
                t.skip++;
                continue;
            }
            st = kr6x_joint_velocity(q, v, out);
            if ((st & KR6X_DAMPED) != 0) {
                t.skip++;
                continue;
            }
            compare(&t, s, st, out, KR6X_JOINT_VELOCITY_QD_FRAC, e, c->qd, NJ);
        }
        report(&t);
    }
#endif
    printf("%ld passed, %ld failed\n", n_pass, n_fail);
    return n_fail != 0;
}
