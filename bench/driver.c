/* kr6gen benchmark driver (fixed source; see bench.h).
 *
 *   bench list                     item ids, one a line
 *   bench time REPS BATCH_NS [ID...]  calibrate every item to batches of at least
 *                                  BATCH_NS ns, then REPS rounds over all items
 *                                  (round robin, so a change in machine load hits
 *                                  every item alike); prints "T id calls ns/call..."
 *   bench callgrind N [ID...]      every item (or the IDs) once with N calls, for
 *                                  valgrind --tool=callgrind (inclusive cost of
 *                                  bench_run_<id> / N = instructions per call)
 *   bench verify                   "V id ref max_rel max_abs": baselines against
 *                                  kr6gen's f64 kernels on every input set
 *   bench stats                    "S key value": IK convergence and accuracy
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench.h"

volatile double bench_sink = 0.0;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* the ids given on the command line (none: every item) */
static int n_want = 0;
static char **want = NULL;

static int selected(const char *id)
{
    int i;
    if (n_want == 0) {
        return 1;
    }
    for (i = 0; i < n_want; ++i) {
        if (strcmp(id, want[i]) == 0) {
            return 1;
        }
    }
    return 0;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static int mode_time(int reps, double batch_ns)
{
    int i, r, m = 0;
    long *calls = (long *)calloc((size_t)bench_n_items, sizeof(long));
    double *ns = (double *)calloc((size_t)bench_n_items * (size_t)reps, sizeof(double));
    if (!calls || !ns) {
        fprintf(stderr, "bench: out of memory\n");
        return 1;
    }
    /* calibration: double the batch until it lasts batch_ns (median of 3) */
    for (i = 0; i < bench_n_items; ++i) {
        long n = 16;
        if (!selected(bench_items[i].id)) {
            continue;
        }
        ++m;
        bench_items[i].run(n); /* warm up */
        for (;;) {
            double t[3];
            int k;
            for (k = 0; k < 3; ++k) {
                double t0 = now_ns();
                bench_items[i].run(n);
                t[k] = now_ns() - t0;
            }
            qsort(t, 3, sizeof(double), cmp_double);
            if (t[1] >= batch_ns || n >= (1L << 30)) {
                break;
            }
            n *= 2;
        }
        calls[i] = n;
    }
    if (m == 0) {
        fprintf(stderr, "bench: no item selected\n");
        return 1;
    }
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < bench_n_items; ++i) {
            double t0;
            if (!calls[i]) {
                continue;
            }
            t0 = now_ns();
            bench_items[i].run(calls[i]);
            ns[(size_t)i * (size_t)reps + (size_t)r] = (now_ns() - t0) / (double)calls[i];
        }
    }
    for (i = 0; i < bench_n_items; ++i) {
        if (!calls[i]) {
            continue;
        }
        printf("T %s %ld", bench_items[i].id, calls[i]);
        for (r = 0; r < reps; ++r) {
            printf(" %.4f", ns[(size_t)i * (size_t)reps + (size_t)r]);
        }
        printf("\n");
    }
    free(calls);
    free(ns);
    return 0;
}

static int mode_callgrind(long n)
{
    int i;
    for (i = 0; i < bench_n_items; ++i) {
        if (selected(bench_items[i].id)) {
            bench_items[i].run(n);
            printf("C %s %ld\n", bench_items[i].id, n);
        }
    }
    return 0;
}

static int mode_verify(void)
{
    int i;
    for (i = 0; i < bench_n_checks; ++i) {
        double rel = 0.0, abs_ = 0.0;
        bench_checks[i].check(&rel, &abs_);
        printf("V %s %s %.6e %.6e\n", bench_checks[i].id, bench_checks[i].ref, rel, abs_);
    }
    return 0;
}

int main(int argc, char **argv)
{
    int i;
    if (argc < 2) {
        fprintf(stderr, "usage: %s list | time REPS BATCH_NS [ID...] | callgrind N [ID...] | "
                        "verify | stats\n", argv[0]);
        return 2;
    }
    bench_init();
    if (strcmp(argv[1], "list") == 0) {
        for (i = 0; i < bench_n_items; ++i) {
            printf("%s\n", bench_items[i].id);
        }
        return 0;
    }
    if (strcmp(argv[1], "time") == 0 && argc >= 4) {
        n_want = argc - 4;
        want = argv + 4;
        return mode_time(atoi(argv[2]), atof(argv[3]));
    }
    if (strcmp(argv[1], "callgrind") == 0 && argc >= 3) {
        n_want = argc - 3;
        want = argv + 3;
        return mode_callgrind(atol(argv[2]));
    }
    if (strcmp(argv[1], "verify") == 0) {
        return mode_verify();
    }
    if (strcmp(argv[1], "stats") == 0) {
        bench_stats();
        return 0;
    }
    fprintf(stderr, "bench: unknown mode %s\n", argv[1]);
    return 2;
}
