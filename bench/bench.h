/* kr6gen benchmark harness: shared declarations.
 *
 * The driver (driver.c) is fixed; the item tables, input data and baseline
 * sources are written by kr6gen/benchmarks/ into bench/out/build/ for every run.
 * Every measured item is a function bench_run_<id>(n) that makes n calls of one
 * implementation, cycling through BENCH_NIN precomputed input sets (so nothing
 * can be hoisted out of the loop) and handing every output object to BENCH_KEEP
 * (so no call and no store can be dropped, while the loop adds no arithmetic of
 * its own, whatever the number of outputs). Kernels live in other translation
 * units and there is no LTO.
 */
#ifndef KR6GEN_BENCH_H
#define KR6GEN_BENCH_H

#define BENCH_NIN 256
#define BENCH_MASK (BENCH_NIN - 1)

typedef void (*bench_run_fn)(long n);

typedef struct {
    const char *id;   /* "<impl>/<kernel>", e.g. "f64/inverse_dynamics" */
    bench_run_fn run;
} bench_item;

/* A check of one implementation against a reference (same inputs). */
typedef struct {
    const char *id;
    const char *ref;
    /* fills max relative (2-norm) and max absolute difference over all inputs */
    void (*check)(double *max_rel, double *max_abs);
} bench_check;

extern volatile double bench_sink;

/* The compiler must assume the object at p is read here (an empty GNU C asm
 * statement with a memory clobber, as Google Benchmark's DoNotOptimize): it
 * emits no instruction. gcc and clang accept it in every -std mode. */
#define BENCH_KEEP(p) __asm__ __volatile__("" : : "r"((const void *)(p)) : "memory")

/* written per run (bench_table.c) */
extern const bench_item bench_items[];
extern const int bench_n_items;
extern const bench_check bench_checks[];
extern const int bench_n_checks;
void bench_init(void);
void bench_stats(void); /* prints "S key value" lines */

#endif
