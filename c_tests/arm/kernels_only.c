/* Every kernel called once, nothing else: the Cortex-M4F image of the kernels
 * alone, whose symbols show which run-time helpers the kernels pull in (the
 * f32 image must hold no __aeabi_d* soft-double helper, no double libm). Any
 * model: the kernels and their argument sizes come from the golden header's
 * macros (KR6G_SIZES_ONLY: its macros without its data). */
#ifndef KR6G_KERNELS_INCLUDE
#define KR6G_KERNELS_INCLUDE "kr6.h"
#endif
#ifndef KR6G_GOLDEN_INCLUDE
#define KR6G_GOLDEN_INCLUDE "kr6_golden.h"
#endif
#include KR6G_KERNELS_INCLUDE
#define KR6G_SIZES_ONLY 1
#include KR6G_GOLDEN_INCLUDE

#ifdef KR6G_F32
typedef float real;
#else
typedef double real;
#endif

static volatile real sink;
static volatile int isink;

static void use(const real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        sink = x[i];
    }
}

#define CALL_1(name) KR6G_FN(name)(q, o)
#define CALL_2(name) KR6G_FN(name)(q, qd, o)
#define CALL_3(name) KR6G_FN(name)(q, qd, qdd, o)
#define CALL_EXPR(name, nin, nout) \
    CALL_##nin(name);              \
    use(o, nout);

int main(void)
{
    real q[KR6G_NJ], qd[KR6G_NJ], qdd[KR6G_NJ], p[3], o[KR6G_MAX_OUT];
    int i, it = 0;
    for (i = 0; i < KR6G_NJ; ++i) {
        q[i] = sink;
        qd[i] = sink;
        qdd[i] = sink;
    }
    for (i = 0; i < 3; ++i) {
        p[i] = sink;
    }
    KR6G_EXPR_KERNELS(CALL_EXPR)
#ifdef KR6G_SIZE_ik_q
    isink = KR6G_FN(ik)(p, q, isink, o);
    use(o, KR6G_SIZE_ik_q);
#endif
    isink = KR6G_FN(ik_newton)(p, q, sink, isink, o, &it);
    use(o, KR6G_NJ);
    isink = it;
    isink = KR6G_FN(forward_dynamics)(q, qd, qdd, o);
    use(o, KR6G_NJ);
    isink = KR6G_FN(joint_velocity)(q, p, o);
    use(o, KR6G_NJ);
    return isink;
}
