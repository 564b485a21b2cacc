/* libFuzzer harness for the fixed-point variant of any arm of 1 to 7 joints
 * (generated/fixed/kr6.h, or another model's <prefix>.h through c_tests/Makefile's
 * names header).
 *
 * The arm's sizes and boxes come from the header: fx_arrays.h (made by
 * c_tests/Makefile with fuzz/fx_arrays.awk, included as -DKR6X_FX_ARRAYS='"fx_arrays.h"')
 * lists each per-index family of its macros as an initialiser, FX_Q_MIN =
 * {KR6X_Q0_MIN, ..} and FX_Q_MIN_N = n, the same for every input box (QD, QDD,
 * TAU, V, P, TARGET) and every output's error bounds (FX_MASS_MATRIX_D_ERR, ..).
 * Without it (a bare compile beside the header) the harness takes a 3-joint arm's
 * families by name, and refuses another arm. Every kernel the header announces
 * (KR6X_HAS_<KERNEL>) is called, with argument sizes from n (checked against the
 * header's own count of each output's bounds); the rest are left out.
 *
 * Each input is read as a mode byte and little-endian 32-bit words. Mode bit 0
 * set: the words are mapped into the declared domain (KR6X_*_MIN/MAX), and
 * every kernel must return KR6X_OK. Clear: the words are used raw (mostly
 * outside the domain), and every kernel must return KR6X_OK or KR6X_CLAMPED,
 * the latter exactly when an input lies outside the domain. The words past each
 * output's size must keep the pattern they were filled with (no write beyond
 * it); on one input in four (mode bits 3 and 4 set) every kernel is called a
 * second time, into a buffer filled with another pattern: the two calls must
 * return the same status and the same outputs (each output written on every
 * path, nothing read from the output buffer).
 *
 * Between kernels, at the saturated inputs, the identities of the model hold
 * within the header's bounds (each kernel within its bound of the exact
 * value, the harness's own products and sums in double with their rounding
 * charged): fk_pose's p column = fk_position; the position Jacobian = the
 * geometric Jacobian's rows 0-2; coriolis h_i = qd^T H_i qd (coriolis_matrices);
 * inverse_dynamics = D qdd + h + c; energy E[0] = qd^T D qd / 2; and D qdd + h
 * + c = tau at forward_dynamics' qdd. For a model whose drives' friction tau_f(qd)
 * is in tau (FX_TAU_FRICTION, which fx_arrays.h defines from the header's
 * <P>X_TAU_FRICTION; the header does not carry the friction's parameters) the
 * two identities with tau become tau(q, qd, qdd) - tau(q, qd, 0)
 * = D qdd, in which tau_f, h and c cancel, and the forward dynamics' is left out.
 *
 * sincos gets a raw word and must return |s|, |c| <= 1 + its bound (Q1.30);
 * sqrt gets a raw word and a scale and must return the correctly rounded root.
 * Then forward_dynamics (OK or CLAMPED as above), joint_velocity (the same,
 * with DAMPED allowed, and |qd_i| within the header's stated maximum on
 * DAMPED), ik (the closed form of a 3-joint arm: documented flags only,
 * CLAMPED exactly when p or q_prev lies outside its box, angles within the
 * joint limits unless LIMITS, errors only UNREACHABLE and SHOULDER_AXIS; and
 * in-domain: the target fk_position(q) with q_prev = q gives back q1 within
 * the header's bound, as the representative nearest q_prev), ik_newton
 * (max_iter 0..23 in-domain, -4..19 raw; statuses, CLAMPED exactly when target,
 * q_init, tol or max_iter is saturated, iterations, q in the joint limits, the
 * stopping rule re-checked by kr6x_fk_position) and atan2 (|result| <= pi + its
 * bound).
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
#include <string.h>

#include "kr6.h"
#ifdef KR6X_FX_ARRAYS
#include KR6X_FX_ARRAYS
#else
/* built without the Makefile's fx_arrays.h (a bare compile of this file beside a
 * fixed header, as tests/test_fuzz.py's libFuzzer build does): the arrays of a
 * 3-joint arm (the KR 6's) from the header's macros by name */
#if !defined(KR6X_Q2_MIN) || defined(KR6X_Q3_MIN)
#error "fuzz_fixed.c: for an arm of other than 3 joints, build through c_tests/Makefile (fx_arrays.h)"
#endif
#define FX_I(P, i, S) P##i##S
#define FX_L2(P, S) {FX_I(P, 0, S), FX_I(P, 1, S)}
#define FX_L3(P, S) {FX_I(P, 0, S), FX_I(P, 1, S), FX_I(P, 2, S)}
#define FX_L9(P, S) {FX_I(P, 0, S), FX_I(P, 1, S), FX_I(P, 2, S), FX_I(P, 3, S), FX_I(P, 4, S), \
    FX_I(P, 5, S), FX_I(P, 6, S), FX_I(P, 7, S), FX_I(P, 8, S)}
#define FX_L12(P, S) {FX_I(P, 0, S), FX_I(P, 1, S), FX_I(P, 2, S), FX_I(P, 3, S), FX_I(P, 4, S), \
    FX_I(P, 5, S), FX_I(P, 6, S), FX_I(P, 7, S), FX_I(P, 8, S), FX_I(P, 9, S), \
    FX_I(P, 10, S), FX_I(P, 11, S)}
#define FX_L18(P, S) {FX_I(P, 0, S), FX_I(P, 1, S), FX_I(P, 2, S), FX_I(P, 3, S), FX_I(P, 4, S), \
    FX_I(P, 5, S), FX_I(P, 6, S), FX_I(P, 7, S), FX_I(P, 8, S), FX_I(P, 9, S), \
    FX_I(P, 10, S), FX_I(P, 11, S), FX_I(P, 12, S), FX_I(P, 13, S), FX_I(P, 14, S), \
    FX_I(P, 15, S), FX_I(P, 16, S), FX_I(P, 17, S)}
#define FX_L27(P, S) {FX_I(P, 0, S), FX_I(P, 1, S), FX_I(P, 2, S), FX_I(P, 3, S), FX_I(P, 4, S), \
    FX_I(P, 5, S), FX_I(P, 6, S), FX_I(P, 7, S), FX_I(P, 8, S), FX_I(P, 9, S), \
    FX_I(P, 10, S), FX_I(P, 11, S), FX_I(P, 12, S), FX_I(P, 13, S), FX_I(P, 14, S), \
    FX_I(P, 15, S), FX_I(P, 16, S), FX_I(P, 17, S), FX_I(P, 18, S), FX_I(P, 19, S), \
    FX_I(P, 20, S), FX_I(P, 21, S), FX_I(P, 22, S), FX_I(P, 23, S), FX_I(P, 24, S), \
    FX_I(P, 25, S), FX_I(P, 26, S)}
#define FX_Q_MIN FX_L3(KR6X_Q, _MIN)
#define FX_Q_MIN_N 3
#define FX_Q_MAX FX_L3(KR6X_Q, _MAX)
#define FX_Q_MAX_N 3
#define FX_QD_MIN FX_L3(KR6X_QD, _MIN)
#define FX_QD_MIN_N 3
#define FX_QD_MAX FX_L3(KR6X_QD, _MAX)
#define FX_QD_MAX_N 3
#define FX_QDD_MIN FX_L3(KR6X_QDD, _MIN)
#define FX_QDD_MIN_N 3
#define FX_QDD_MAX FX_L3(KR6X_QDD, _MAX)
#define FX_QDD_MAX_N 3
#define FX_TAU_MIN FX_L3(KR6X_TAU, _MIN)
#define FX_TAU_MIN_N 3
#define FX_TAU_MAX FX_L3(KR6X_TAU, _MAX)
#define FX_TAU_MAX_N 3
#define FX_V_MIN FX_L3(KR6X_V, _MIN)
#define FX_V_MIN_N 3
#define FX_V_MAX FX_L3(KR6X_V, _MAX)
#define FX_V_MAX_N 3
#define FX_P_MIN FX_L3(KR6X_P, _MIN)
#define FX_P_MIN_N 3
#define FX_P_MAX FX_L3(KR6X_P, _MAX)
#define FX_P_MAX_N 3
#define FX_TARGET_MIN FX_L3(KR6X_TARGET, _MIN)
#define FX_TARGET_MIN_N 3
#define FX_TARGET_MAX FX_L3(KR6X_TARGET, _MAX)
#define FX_TARGET_MAX_N 3
#define FX_FK_POSE_T_ERR FX_L12(KR6X_FK_POSE_T, _ERR)
#define FX_FK_POSE_T_ERR_N 12
#define FX_FK_POSITION_P_ERR FX_L3(KR6X_FK_POSITION_P, _ERR)
#define FX_FK_POSITION_P_ERR_N 3
#define FX_JACOBIAN_J_ERR FX_L9(KR6X_JACOBIAN_J, _ERR)
#define FX_JACOBIAN_J_ERR_N 9
#define FX_GEOMETRIC_JACOBIAN_J_ERR FX_L18(KR6X_GEOMETRIC_JACOBIAN_J, _ERR)
#define FX_GEOMETRIC_JACOBIAN_J_ERR_N 18
#define FX_MASS_MATRIX_D_ERR FX_L9(KR6X_MASS_MATRIX_D, _ERR)
#define FX_MASS_MATRIX_D_ERR_N 9
#define FX_CORIOLIS_MATRICES_H_ERR FX_L27(KR6X_CORIOLIS_MATRICES_H, _ERR)
#define FX_CORIOLIS_MATRICES_H_ERR_N 27
#define FX_CORIOLIS_H_ERR FX_L3(KR6X_CORIOLIS_H, _ERR)
#define FX_CORIOLIS_H_ERR_N 3
#define FX_GRAVITY_C_ERR FX_L3(KR6X_GRAVITY_C, _ERR)
#define FX_GRAVITY_C_ERR_N 3
#define FX_INVERSE_DYNAMICS_TAU_ERR FX_L3(KR6X_INVERSE_DYNAMICS_TAU, _ERR)
#define FX_INVERSE_DYNAMICS_TAU_ERR_N 3
#define FX_ENERGY_E_ERR FX_L2(KR6X_ENERGY_E, _ERR)
#define FX_ENERGY_E_ERR_N 2
#define FX_FORWARD_DYNAMICS_QDD_ERR FX_L3(KR6X_FORWARD_DYNAMICS_QDD, _ERR)
#define FX_FORWARD_DYNAMICS_QDD_ERR_N 3
#endif

/* the arm's joints */
#define NJ FX_Q_MIN_N
#if NJ < 1 || NJ > 7 || FX_Q_MAX_N != NJ
#error "fuzz_fixed.c: the header's joint limits KR6X_Q<i>_MIN/MAX must give 1 to 7 joints"
#endif
/* the longer of n and 3 (the position and velocity vectors of the end frame) */
#define NL (NJ > 3 ? NJ : 3)

/* each output's size from n, against the header's count of its bounds */
#define SZ_FK_POSE 12
#define SZ_FK_POSITION 3
#define SZ_JACOBIAN (3 * NJ)
#define SZ_GEOMETRIC_JACOBIAN (6 * NJ)
#define SZ_MASS_MATRIX (NJ * NJ)
#define SZ_CORIOLIS_MATRICES (NJ * NJ * NJ)
#define SZ_ENERGY 2
#if defined(KR6X_HAS_FK_POSE) && FX_FK_POSE_T_ERR_N != SZ_FK_POSE
#error "fuzz_fixed.c: fk_pose's T is not 12 values"
#endif
#if defined(KR6X_HAS_FK_POSITION) && FX_FK_POSITION_P_ERR_N != SZ_FK_POSITION
#error "fuzz_fixed.c: fk_position's p is not 3 values"
#endif
#if defined(KR6X_HAS_JACOBIAN) && FX_JACOBIAN_J_ERR_N != SZ_JACOBIAN
#error "fuzz_fixed.c: jacobian's J is not 3 x n"
#endif
#if defined(KR6X_HAS_GEOMETRIC_JACOBIAN) && FX_GEOMETRIC_JACOBIAN_J_ERR_N != SZ_GEOMETRIC_JACOBIAN
#error "fuzz_fixed.c: geometric_jacobian's J is not 6 x n"
#endif
#if defined(KR6X_HAS_MASS_MATRIX) && FX_MASS_MATRIX_D_ERR_N != SZ_MASS_MATRIX
#error "fuzz_fixed.c: mass_matrix's D is not n x n"
#endif
#if defined(KR6X_HAS_CORIOLIS_MATRICES) && FX_CORIOLIS_MATRICES_H_ERR_N != SZ_CORIOLIS_MATRICES
#error "fuzz_fixed.c: coriolis_matrices' H is not n x n x n"
#endif
#if defined(KR6X_HAS_CORIOLIS) && FX_CORIOLIS_H_ERR_N != NJ
#error "fuzz_fixed.c: coriolis' h is not n values"
#endif
#if defined(KR6X_HAS_GRAVITY) && FX_GRAVITY_C_ERR_N != NJ
#error "fuzz_fixed.c: gravity's c is not n values"
#endif
#if defined(KR6X_HAS_INVERSE_DYNAMICS) && FX_INVERSE_DYNAMICS_TAU_ERR_N != NJ
#error "fuzz_fixed.c: inverse_dynamics' tau is not n values"
#endif
#if defined(KR6X_HAS_ENERGY) && FX_ENERGY_E_ERR_N != SZ_ENERGY
#error "fuzz_fixed.c: energy's E is not 2 values"
#endif
#if defined(KR6X_HAS_FORWARD_DYNAMICS) && (FX_TAU_MIN_N != NJ || FX_FORWARD_DYNAMICS_QDD_ERR_N != NJ)
#error "fuzz_fixed.c: forward_dynamics' tau and qdd are not n values"
#endif
#if defined(KR6X_HAS_JOINT_VELOCITY) && FX_V_MIN_N != 3
#error "fuzz_fixed.c: joint_velocity's v is not 3 values"
#endif
#if defined(KR6X_HAS_IK) && (NJ != 3 || FX_P_MIN_N != 3)
#error "fuzz_fixed.c: the closed-form ik is the 3-joint arm's"
#endif
#if defined(KR6X_HAS_IK_NEWTON) && FX_TARGET_MIN_N != 3
#error "fuzz_fixed.c: ik_newton's target is not 3 values"
#endif

/* one output buffer: the largest output, and GUARD words past it */
#define SZ_MAX (SZ_CORIOLIS_MATRICES > SZ_GEOMETRIC_JACOBIAN ? SZ_CORIOLIS_MATRICES + SZ_FK_POSE \
                                                             : SZ_GEOMETRIC_JACOBIAN + SZ_FK_POSE)
#define GUARD 4
#define FILL_A ((int32_t)0x5a5a5a5a)
#define FILL_B ((int32_t)-0x25a5a5a6)

/* the input words each input holds: 3n for (q, qd, qdd), 4 max(n, 3) for (tau, v,
 * p, q_prev), 2 + 2 max(n, 3) for Newton, 4 more; the KR 6's 3 joints keep the
 * 128 bytes (and so the inputs) the harness has always replayed */
#define FX_FUZZ_BYTES (NJ <= 3 ? 128 : 1 + 4 * (3 * NJ + 6 * NL + 8))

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

static int outside_n(const int32_t *x, const int32_t *lo, const int32_t *hi, int n)
{
    int i, o = 0;
    for (i = 0; i < n; ++i) {
        o |= x[i] < lo[i] || x[i] > hi[i];
    }
    return o;
}

/* x saturated to [lo, hi], what the kernels compute with */
static void saturate(int32_t *s, const int32_t *x, const int32_t *lo, const int32_t *hi, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        s[i] = x[i] < lo[i] ? lo[i] : (x[i] > hi[i] ? hi[i] : x[i]);
    }
}

/* any kernel at all (a variant may have none of them) */
#if defined(KR6X_HAS_FK_POSE) || defined(KR6X_HAS_FK_POSITION) || defined(KR6X_HAS_JACOBIAN) || \
    defined(KR6X_HAS_GEOMETRIC_JACOBIAN) || defined(KR6X_HAS_MASS_MATRIX) || defined(KR6X_HAS_CORIOLIS_MATRICES) || \
    defined(KR6X_HAS_CORIOLIS) || defined(KR6X_HAS_GRAVITY) || defined(KR6X_HAS_INVERSE_DYNAMICS) || \
    defined(KR6X_HAS_ENERGY) || defined(KR6X_HAS_FORWARD_DYNAMICS) || defined(KR6X_HAS_JOINT_VELOCITY) || \
    defined(KR6X_HAS_IK) || defined(KR6X_HAS_IK_NEWTON)
#define FX_ANY_KERNEL

static void expect(int st, int out)
{
    if (st != (out ? KR6X_CLAMPED : KR6X_OK)) {
        abort();
    }
}

static void fill(int32_t *b, int n, int32_t v)
{
    int i;
    for (i = 0; i < n + GUARD; ++i) {
        b[i] = v;
    }
}

/* nothing written past the output's n words */
static void guard_intact(const int32_t *b, int n, int32_t v)
{
    int i;
    for (i = n; i < n + GUARD; ++i) {
        if (b[i] != v) {
            abort();
        }
    }
}

static int32_t outa[SZ_MAX + GUARD], outb[SZ_MAX + GUARD];
#endif

/* st = CALL with o = outa (filled with FILL_A), its guard intact; on one input in
 * four (twice: mode bits 3 and 4 set) again with o = outb (FILL_B): the same status,
 * the same n outputs, the guard intact. The outputs are in outa. */
#define RUN(n, CALL)                                                                    \
    do {                                                                                \
        int32_t *o = outa;                                                              \
        fill(o, (n), FILL_A);                                                           \
        st = (CALL);                                                                    \
        guard_intact(o, (n), FILL_A);                                                   \
        if (twice) {                                                                    \
            o = outb;                                                                   \
            fill(o, (n), FILL_B);                                                       \
            if ((CALL) != st || memcmp(outa, outb, (size_t)(n) * sizeof outa[0]) != 0) { \
                abort();                                                                \
            }                                                                           \
            guard_intact(o, (n), FILL_B);                                               \
        }                                                                               \
    } while (0)

/* a 2^-fa and b 2^-fb, each within its bound (ea 2^-fa, eb 2^-fb) of one exact
 * value, differ by at most the sum of the bounds: exact in int64 (|a| 2^31 < 2^62) */
/* which identities the variant's kernels allow (the helpers below only then) */
#if (defined(KR6X_HAS_FK_POSE) && defined(KR6X_HAS_FK_POSITION)) || \
    (defined(KR6X_HAS_JACOBIAN) && defined(KR6X_HAS_GEOMETRIC_JACOBIAN))
#define FX_INT_IDENTITIES
#endif
#if (defined(KR6X_HAS_CORIOLIS) && defined(KR6X_HAS_CORIOLIS_MATRICES)) || \
    (defined(KR6X_HAS_MASS_MATRIX) && defined(KR6X_HAS_ENERGY)) || \
    (!defined(FX_TAU_FRICTION) && defined(KR6X_HAS_MASS_MATRIX) && defined(KR6X_HAS_CORIOLIS) && \
     defined(KR6X_HAS_GRAVITY) && \
     (defined(KR6X_HAS_INVERSE_DYNAMICS) || defined(KR6X_HAS_FORWARD_DYNAMICS))) || \
    (defined(FX_TAU_FRICTION) && defined(KR6X_HAS_INVERSE_DYNAMICS) && defined(KR6X_HAS_MASS_MATRIX))
#define FX_DOUBLE_IDENTITIES
#endif
#if defined(FX_INT_IDENTITIES) || defined(FX_DOUBLE_IDENTITIES)

/* the identities between kernels, by number (worst[]: with -DKR6X_FUZZ_REPORT the
 * standalone main prints the largest |difference| / tolerance seen of each) */
enum { ID_POSE, ID_JACOBIAN, ID_CORIOLIS, ID_INVERSE_DYNAMICS, ID_ENERGY, ID_FORWARD_DYNAMICS, N_ID };
#ifdef KR6X_FUZZ_REPORT
static const char *const id_name[N_ID] = {
    "fk_pose p = fk_position", "jacobian = geometric_jacobian rows 0-2",
    "coriolis h_i = qd^T H_i qd",
#ifdef FX_TAU_FRICTION
    "inverse_dynamics(qdd) - (qdd = 0) = D qdd",
#else
    "inverse_dynamics = D qdd + h + c",
#endif
    "energy E[0] = qd^T D qd / 2", "D qdd + h + c = tau at forward_dynamics' qdd"};
#endif
static double worst[N_ID];
static long checked[N_ID];

static void seen(int which, double ratio)
{
    checked[which]++;
    if (ratio > worst[which]) {
        worst[which] = ratio;
    }
}

#endif

#ifdef FX_INT_IDENTITIES
static void agree(int which, int32_t a, int fa, int32_t ea, int32_t b, int fb, int32_t eb)
{
    int f = fa > fb ? fa : fb;
    int64_t sa = (int64_t)1 << (f - fa), sb = (int64_t)1 << (f - fb);
    int64_t d = (int64_t)a * sa - (int64_t)b * sb, t = (int64_t)ea * sa + (int64_t)eb * sb;
    if (d > t || -d > t) {
        abort();
    }
    seen(which, t > 0 ? (double)(d < 0 ? -d : d) / (double)t : 0.0);
}

#endif

#ifdef FX_DOUBLE_IDENTITIES
/* The double-precision side of the identities: the value n 2^-f of a Q format
 * (exact: a power-of-two scale), and a sum of products of such values with the
 * bound of its rounding. acc.s is the computed sum of m terms, each a product of
 * at most 3 factors (2 roundings, relative 2^-53 each) and one addition; acc.a
 * the sum of their magnitudes: |acc.s - exact| <= gamma_(m+2) acc.a <= (m + 3)
 * 2^-53 acc.a (gamma_k = k u / (1 - k u), u = 2^-53, k << 2^40). */
typedef struct {
    double s, a, tol;
    int m;
} acc;

static double val(int32_t n, int f)
{
    return (double)n / (double)((int64_t)1 << f);
}

static double mag(double x)
{
    return x < 0 ? -x : x;
}

static void add(acc *c, double t)
{
    c->s += t;
    c->a += mag(t);
    c->m++;
}

/* |acc.s| must be within acc.tol (the kernels' bounds, a sum of nonnegative terms
 * with relative rounding below 2^-40, covered by the factor) plus the rounding of
 * acc.s itself */
static void vanishes(int which, const acc *c)
{
    double eps = 1.1102230246251565e-16; /* 2^-53 */
    double t = c->tol * (1.0 + 1e-12) + (double)(c->m + 3) * eps * c->a;
    if (mag(c->s) > t) {
        abort();
    }
    seen(which, t > 0 ? mag(c->s) / t : 0.0);
}

#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const int32_t qlo[NJ] = FX_Q_MIN, qhi[NJ] = FX_Q_MAX;
    /* the header defines an input's domain where a kernel of the variant takes it */
#ifdef KR6X_QD_FRAC
    static const int32_t vlo[NJ] = FX_QD_MIN, vhi[NJ] = FX_QD_MAX;
#endif
#ifdef KR6X_QDD_FRAC
    static const int32_t alo[NJ] = FX_QDD_MIN, ahi[NJ] = FX_QDD_MAX;
#endif
    reader r;
    int32_t q[NJ], qd[NJ], qdd[NJ], qs[NJ], qds[NJ], qdds[NJ], s, c, a;
    int i, k, mode, twice, oq, oqd, oqdd, st;
    /* each present kernel's outputs, for the identities between kernels */
#ifdef KR6X_HAS_FK_POSE
    int32_t T[SZ_FK_POSE];
    static const int32_t eT[SZ_FK_POSE] = FX_FK_POSE_T_ERR;
#endif
#ifdef KR6X_HAS_FK_POSITION
    int32_t P[SZ_FK_POSITION];
    static const int32_t eP[SZ_FK_POSITION] = FX_FK_POSITION_P_ERR;
#endif
#ifdef KR6X_HAS_JACOBIAN
    int32_t J[SZ_JACOBIAN];
    static const int32_t eJ[SZ_JACOBIAN] = FX_JACOBIAN_J_ERR;
#endif
#ifdef KR6X_HAS_GEOMETRIC_JACOBIAN
    int32_t G[SZ_GEOMETRIC_JACOBIAN];
    static const int32_t eG[SZ_GEOMETRIC_JACOBIAN] = FX_GEOMETRIC_JACOBIAN_J_ERR;
#endif
#ifdef KR6X_HAS_MASS_MATRIX
    int32_t D[SZ_MASS_MATRIX];
    static const int32_t eD[SZ_MASS_MATRIX] = FX_MASS_MATRIX_D_ERR;
#endif
#ifdef KR6X_HAS_CORIOLIS_MATRICES
    static int32_t H[SZ_CORIOLIS_MATRICES];
    static const int32_t eH[SZ_CORIOLIS_MATRICES] = FX_CORIOLIS_MATRICES_H_ERR;
#endif
#ifdef KR6X_HAS_CORIOLIS
    int32_t h[NJ];
    static const int32_t eh[NJ] = FX_CORIOLIS_H_ERR;
#endif
#ifdef KR6X_HAS_GRAVITY
    int32_t g[NJ];
    static const int32_t eg[NJ] = FX_GRAVITY_C_ERR;
#endif
#ifdef KR6X_HAS_INVERSE_DYNAMICS
    int32_t tau_id[NJ];
    static const int32_t etau[NJ] = FX_INVERSE_DYNAMICS_TAU_ERR;
#endif
#ifdef KR6X_HAS_ENERGY
    int32_t E[SZ_ENERGY];
    static const int32_t eE[SZ_ENERGY] = FX_ENERGY_E_ERR;
#endif
    /* the bounds of a kernel whose partner in an identity is not in the variant */
#ifdef KR6X_HAS_FK_POSE
    (void)eT;
#endif
#ifdef KR6X_HAS_FK_POSITION
    (void)eP;
#endif
#ifdef KR6X_HAS_JACOBIAN
    (void)eJ;
#endif
#ifdef KR6X_HAS_GEOMETRIC_JACOBIAN
    (void)eG;
#endif
#ifdef KR6X_HAS_MASS_MATRIX
    (void)eD;
#endif
#ifdef KR6X_HAS_CORIOLIS_MATRICES
    (void)eH;
#endif
#ifdef KR6X_HAS_CORIOLIS
    (void)eh;
#endif
#ifdef KR6X_HAS_GRAVITY
    (void)eg;
#endif
#ifdef KR6X_HAS_INVERSE_DYNAMICS
    (void)etau;
#endif
#ifdef KR6X_HAS_ENERGY
    (void)eE;
#endif
    if (size < 1) {
        return 0;
    }
    r.d = data;
    r.n = size;
    r.pos = 1;
    mode = data[0] & 1;
    twice = (data[0] & 0x18) == 0x18;
    for (i = 0; i < NJ; ++i) {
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
    oq = outside_n(q, qlo, qhi, NJ);
    saturate(qs, q, qlo, qhi, NJ);
#ifdef KR6X_QD_FRAC
    oqd = outside_n(qd, vlo, vhi, NJ);
    saturate(qds, qd, vlo, vhi, NJ);
#else
    oqd = 0;
    memcpy(qds, qd, sizeof qd);
#endif
#ifdef KR6X_QDD_FRAC
    oqdd = outside_n(qdd, alo, ahi, NJ);
    saturate(qdds, qdd, alo, ahi, NJ);
#else
    oqdd = 0;
    memcpy(qdds, qdd, sizeof qdd);
#endif
    /* every use below may be left out */
    (void)st;
    (void)oq;
    (void)twice;
    (void)qds;
    (void)qdds;
    (void)oqd;
    (void)oqdd;
    (void)k;
    /* a model whose ranges one kernel's integers cannot hold has a variant without
     * it (the header's "not in this variant"): each kernel only where KR6X_HAS_ */
#ifdef KR6X_HAS_FK_POSE
    RUN(SZ_FK_POSE, kr6x_fk_pose(q, o));
    expect(st, oq);
    memcpy(T, outa, sizeof T);
#endif
#ifdef KR6X_HAS_FK_POSITION
    RUN(SZ_FK_POSITION, kr6x_fk_position(q, o));
    expect(st, oq);
    memcpy(P, outa, sizeof P);
#endif
#ifdef KR6X_HAS_JACOBIAN
    RUN(SZ_JACOBIAN, kr6x_jacobian(q, o));
    expect(st, oq);
    memcpy(J, outa, sizeof J);
#endif
#ifdef KR6X_HAS_GEOMETRIC_JACOBIAN
    RUN(SZ_GEOMETRIC_JACOBIAN, kr6x_geometric_jacobian(q, o));
    expect(st, oq);
    memcpy(G, outa, sizeof G);
#endif
#ifdef KR6X_HAS_MASS_MATRIX
    RUN(SZ_MASS_MATRIX, kr6x_mass_matrix(q, o));
    expect(st, oq);
    memcpy(D, outa, sizeof D);
#endif
#ifdef KR6X_HAS_CORIOLIS_MATRICES
    RUN(SZ_CORIOLIS_MATRICES, kr6x_coriolis_matrices(q, o));
    expect(st, oq);
    memcpy(H, outa, sizeof H);
#endif
#ifdef KR6X_HAS_CORIOLIS
    RUN(NJ, kr6x_coriolis(q, qd, o));
    expect(st, oq || oqd);
    memcpy(h, outa, sizeof h);
#endif
#ifdef KR6X_HAS_GRAVITY
    RUN(NJ, kr6x_gravity(q, o));
    expect(st, oq);
    memcpy(g, outa, sizeof g);
#endif
#ifdef KR6X_HAS_INVERSE_DYNAMICS
    RUN(NJ, kr6x_inverse_dynamics(q, qd, qdd, o));
    expect(st, oq || oqd || oqdd);
    memcpy(tau_id, outa, sizeof tau_id);
#endif
#ifdef KR6X_HAS_ENERGY
    RUN(SZ_ENERGY, kr6x_energy(q, qd, o));
    expect(st, oq || oqd);
    memcpy(E, outa, sizeof E);
#endif

    /* the identities between the kernels, at the saturated inputs (qs, qds, qdds) */
#if defined(KR6X_HAS_FK_POSE) && defined(KR6X_HAS_FK_POSITION)
    for (i = 0; i < 3; ++i) { /* T = [R | p], 3 x 4 row-major */
        agree(ID_POSE, T[4 * i + 3], KR6X_FK_POSE_T_FRAC, eT[4 * i + 3], P[i], KR6X_FK_POSITION_P_FRAC, eP[i]);
    }
#endif
#if defined(KR6X_HAS_JACOBIAN) && defined(KR6X_HAS_GEOMETRIC_JACOBIAN)
    for (i = 0; i < SZ_JACOBIAN; ++i) { /* rows 0-2 of the 6 x n J */
        agree(ID_JACOBIAN, J[i], KR6X_JACOBIAN_J_FRAC, eJ[i], G[i], KR6X_GEOMETRIC_JACOBIAN_J_FRAC, eG[i]);
    }
#endif
#if defined(KR6X_HAS_CORIOLIS) && defined(KR6X_HAS_CORIOLIS_MATRICES)
    for (i = 0; i < NJ; ++i) { /* h_i - sum_km H_ikm qd_k qd_m */
        acc e = {0.0, 0.0, 0.0, 0};
        int m;
        add(&e, val(h[i], KR6X_CORIOLIS_H_FRAC));
        e.tol = val(eh[i], KR6X_CORIOLIS_H_FRAC);
        for (k = 0; k < NJ; ++k) {
            for (m = 0; m < NJ; ++m) {
                double w = val(qds[k], KR6X_QD_FRAC) * val(qds[m], KR6X_QD_FRAC);
                add(&e, -val(H[NJ * NJ * i + NJ * k + m], KR6X_CORIOLIS_MATRICES_H_FRAC) * w);
                e.tol += val(eH[NJ * NJ * i + NJ * k + m], KR6X_CORIOLIS_MATRICES_H_FRAC) * mag(w);
            }
        }
        vanishes(ID_CORIOLIS, &e);
    }
#endif
#if defined(FX_TAU_FRICTION) && defined(KR6X_HAS_INVERSE_DYNAMICS) && defined(KR6X_HAS_MASS_MATRIX)
    { /* with the drives' friction tau_f(qd) in tau (whose parameters the header does not
       * carry): tau(q, qd, qdd) - tau(q, qd, 0) - D qdd, tau_f and h + c cancelling */
        static const int32_t zero[NJ];
        int32_t tau0[NJ], z[NJ];
        saturate(z, zero, alo, ahi, NJ); /* qdd = 0, or the box's nearest point */
        (void)kr6x_inverse_dynamics(q, qd, z, tau0);
        for (i = 0; i < NJ; ++i) {
            acc e = {0.0, 0.0, 0.0, 0};
            add(&e, val(tau_id[i], KR6X_INVERSE_DYNAMICS_TAU_FRAC));
            add(&e, -val(tau0[i], KR6X_INVERSE_DYNAMICS_TAU_FRAC));
            e.tol = 2.0 * val(etau[i], KR6X_INVERSE_DYNAMICS_TAU_FRAC);
            for (k = 0; k < NJ; ++k) {
                double x = val(qdds[k], KR6X_QDD_FRAC) - val(z[k], KR6X_QDD_FRAC); /* exact */
                add(&e, -val(D[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC) * x);
                e.tol += val(eD[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC) * mag(x);
            }
            vanishes(ID_INVERSE_DYNAMICS, &e);
        }
    }
#elif defined(KR6X_HAS_INVERSE_DYNAMICS) && defined(KR6X_HAS_MASS_MATRIX) && \
    defined(KR6X_HAS_CORIOLIS) && defined(KR6X_HAS_GRAVITY)
    for (i = 0; i < NJ; ++i) { /* tau_i - sum_k D_ik qdd_k - h_i - c_i */
        acc e = {0.0, 0.0, 0.0, 0};
        add(&e, val(tau_id[i], KR6X_INVERSE_DYNAMICS_TAU_FRAC));
        add(&e, -val(h[i], KR6X_CORIOLIS_H_FRAC));
        add(&e, -val(g[i], KR6X_GRAVITY_C_FRAC));
        e.tol = val(etau[i], KR6X_INVERSE_DYNAMICS_TAU_FRAC) + val(eh[i], KR6X_CORIOLIS_H_FRAC) +
                val(eg[i], KR6X_GRAVITY_C_FRAC);
        for (k = 0; k < NJ; ++k) {
            double x = val(qdds[k], KR6X_QDD_FRAC);
            add(&e, -val(D[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC) * x);
            e.tol += val(eD[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC) * mag(x);
        }
        vanishes(ID_INVERSE_DYNAMICS, &e);
    }
#endif
#if defined(KR6X_HAS_ENERGY) && defined(KR6X_HAS_MASS_MATRIX)
    { /* E[0] - qd^T D qd / 2 */
        acc e = {0.0, 0.0, 0.0, 0};
        add(&e, val(E[0], KR6X_ENERGY_E_FRAC));
        e.tol = val(eE[0], KR6X_ENERGY_E_FRAC);
        for (i = 0; i < NJ; ++i) {
            for (k = 0; k < NJ; ++k) {
                double w = 0.5 * val(qds[i], KR6X_QD_FRAC) * val(qds[k], KR6X_QD_FRAC);
                add(&e, -val(D[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC) * w);
                e.tol += val(eD[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC) * mag(w);
            }
        }
        vanishes(ID_ENERGY, &e);
    }
#endif

    /* the procedural kernels: forward dynamics, joint velocities, closed-form IK */
    {
#ifdef KR6X_HAS_FORWARD_DYNAMICS
        static const int32_t tlo[NJ] = FX_TAU_MIN, thi[NJ] = FX_TAU_MAX;
        static const int32_t efd[NJ] = FX_FORWARD_DYNAMICS_QDD_ERR;
#endif
#ifdef KR6X_HAS_JOINT_VELOCITY
        static const int32_t wlo[3] = FX_V_MIN, whi[3] = FX_V_MAX;
#endif
#ifdef KR6X_HAS_IK
        static const int32_t plo[3] = FX_P_MIN, phi[3] = FX_P_MAX;
        int op, oqp, branch;
#endif
        int32_t tau[NJ], v[3], p[3], qp[NJ];
#ifdef KR6X_HAS_FORWARD_DYNAMICS
        (void)efd; /* used where D, h and c are in the variant */
#endif
        /* the KR 6's order of the words (i < 3: tau, v, p, q_prev), extended */
        for (i = 0; i < NL; ++i) {
            if (i < NJ) {
                tau[i] = next_word(&r);
            }
            if (i < 3) {
                v[i] = next_word(&r);
                p[i] = next_word(&r);
            }
            if (i < NJ) {
                qp[i] = next_word(&r);
            }
            if (mode) {
#ifdef KR6X_HAS_FORWARD_DYNAMICS
                if (i < NJ) {
                    tau[i] = into(tau[i], tlo[i], thi[i]);
                }
#endif
#ifdef KR6X_HAS_JOINT_VELOCITY
                if (i < 3) {
                    v[i] = into(v[i], wlo[i], whi[i]);
                }
#endif
#ifdef KR6X_HAS_IK
                p[i] = into(p[i], plo[i], phi[i]);
#endif
                if (i < NJ) {
                    qp[i] = into(qp[i], qlo[i], qhi[i]);
                }
            }
        }
        (void)tau;
        (void)v;
        (void)p;
        (void)qp;
#ifdef KR6X_HAS_FORWARD_DYNAMICS
        RUN(NJ, kr6x_forward_dynamics(q, qd, tau, o));
        expect(st, oq || oqd || outside_n(tau, tlo, thi, NJ));
#if defined(KR6X_HAS_MASS_MATRIX) && defined(KR6X_HAS_CORIOLIS) && defined(KR6X_HAS_GRAVITY) && \
    !defined(FX_TAU_FRICTION)
        { /* D qdd + h + c - tau at the returned qdd: (D - D*) qdd + D* (qdd - qdd*) + (h
           * - h*) + (c - c*), |D*_ik| <= |D_ik| + its bound (* the exact values) */
            int32_t taus[NJ];
            saturate(taus, tau, tlo, thi, NJ);
            for (i = 0; i < NJ; ++i) {
                acc e = {0.0, 0.0, 0.0, 0};
                add(&e, -val(taus[i], KR6X_TAU_FRAC));
                add(&e, val(h[i], KR6X_CORIOLIS_H_FRAC));
                add(&e, val(g[i], KR6X_GRAVITY_C_FRAC));
                e.tol = val(eh[i], KR6X_CORIOLIS_H_FRAC) + val(eg[i], KR6X_GRAVITY_C_FRAC);
                for (k = 0; k < NJ; ++k) {
                    double x = val(outa[k], KR6X_FORWARD_DYNAMICS_QDD_FRAC);
                    double d = val(D[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC);
                    double ed = val(eD[NJ * i + k], KR6X_MASS_MATRIX_D_FRAC);
                    add(&e, d * x);
                    e.tol += ed * mag(x) + (mag(d) + ed) * val(efd[k], KR6X_FORWARD_DYNAMICS_QDD_FRAC);
                }
                vanishes(ID_FORWARD_DYNAMICS, &e);
            }
        }
#endif
#endif
#ifdef KR6X_HAS_JOINT_VELOCITY
        RUN(NJ, kr6x_joint_velocity(q, v, o));
        expect(st & ~KR6X_DAMPED, oq || outside_n(v, wlo, whi, 3));
        for (i = 0; i < NJ; ++i) {
            /* |qd| within its documented range (the format's, the header's Qm.f) */
            if (outa[i] == INT32_MIN) {
                abort();
            }
            /* the damped branch: |qd_i| within the maximum the header states */
            if ((st & KR6X_DAMPED) != 0 && (outa[i] > KR6X_JOINT_VELOCITY_QD_DAMPED_MAX ||
                                            outa[i] < -KR6X_JOINT_VELOCITY_QD_DAMPED_MAX)) {
                abort();
            }
        }
#endif
#ifdef KR6X_HAS_IK
        branch = (int)(data[0] >> 1) & 3;
        op = outside_n(p, plo, phi, 3);
        oqp = outside_n(qp, qlo, qhi, 3);
        RUN(3, kr6x_ik(p, qp, branch, o));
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
                if ((outa[i] < qlo[i] || outa[i] > qhi[i]) && (st & KR6X_LIMITS) == 0) {
                    abort();
                }
                /* on or beyond a limit (an angle just outside rounds onto it) */
                lim |= outa[i] <= qlo[i] || outa[i] >= qhi[i];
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
            int32_t pq[3], qk[3];
            int64_t rho = 0, exy, tol;
            int sk;
            for (i = 0; i < 3; ++i) {
                pq[i] = KR6X_P_FROM_FK_POSITION_P(P[i]);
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
            static const int32_t nlo[3] = FX_TARGET_MIN, nhi[3] = FX_TARGET_MAX;
            int32_t tg[3], qi[NJ], tol = next_word(&r), tc[3], pk[3];
            int mi = (int)(uint8_t)next_word(&r) % 24 - (mode ? 0 : 4), iters = -1, iters2 = -1, ot;
            for (i = 0; i < NL; ++i) {
                if (i < 3) {
                    tg[i] = next_word(&r);
                }
                if (i < NJ) {
                    qi[i] = next_word(&r);
                }
                if (mode) {
                    if (i < 3) {
                        tg[i] = into(tg[i], nlo[i], nhi[i]);
                    }
                    if (i < NJ) {
                        qi[i] = into(qi[i], qlo[i], qhi[i]);
                    }
                }
            }
            if (mode) {
                tol = into(tol, 0, (int32_t)1 << (10 + ((data[size - 1] >> 3) & 15)));
            }
            ot = outside_n(tg, nlo, nhi, 3) || outside_n(qi, qlo, qhi, NJ) || tol < 0 || mi < 0;
            /* the second call's count must be the first's */
            RUN(NJ, kr6x_ik_newton(tg, qi, tol, mi, o, o == outa ? &iters : &iters2));
            if (twice && iters2 != iters) {
                abort();
            }
            mi = mi < 0 ? 0 : mi;
            if (st == KR6X_E_NOT_CONVERGED) {
                if (iters != mi) {
                    abort();
                }
            } else if (st != (ot ? KR6X_CLAMPED : KR6X_OK) || iters < 0 || iters > mi) {
                abort();
            }
            if (outside_n(outa, qlo, qhi, NJ)) {
                abort();
            }
#ifdef KR6X_HAS_FK_POSITION /* (the Newton IK's variant always has it) */
            if (st >= 0) {
                int64_t e2 = 0, tl = tol < 0 ? 0 : tol;
                (void)kr6x_fk_position(outa, pk);
                for (i = 0; i < 3; ++i) {
                    tc[i] = tg[i] < nlo[i] ? nlo[i] : (tg[i] > nhi[i] ? nhi[i] : tg[i]);
                    e2 += ((int64_t)pk[i] - tc[i]) * ((int64_t)pk[i] - tc[i]) / 4;
                }
                if (e2 > tl * tl / 4) {
                    abort();
                }
            }
#else
            (void)tc;
            (void)pk;
#endif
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
    static uint8_t buf[FX_FUZZ_BYTES];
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
#if defined(KR6X_FUZZ_REPORT) && (defined(FX_INT_IDENTITIES) || defined(FX_DOUBLE_IDENTITIES))
    for (j = 0; j < N_ID; ++j) {
        if (checked[j] > 0) {
            printf("%-46s %9ld checks, worst |difference| / tolerance %.3g\n", id_name[j],
                   checked[j], worst[j]);
        }
    }
#endif
    /* every check aborts on failure: reaching here means all inputs passed */
    printf("%ld passed, 0 failed\n", n);
    return 0;
}
#endif
