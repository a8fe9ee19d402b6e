/*
 * lsqi-bench TABLE FROM TO: the C runtime's figures for `make bench` (benchmarks/bench_c.py).
 *
 * Reads one state from stdin (2 k_src numbers: eta, then eta_dot) and prints, one per line,
 * "name least_seconds median_seconds rounds calls_per_round" for: opening the table, forming
 * the lsqi transition, and applying it (lsqi with and without diagnostics, pinv with
 * diagnostics), then "iterations IT_DISP IT_VEL".  Each figure is the least and the median over
 * rounds of the mean time of a round's calls, in this thread's CPU time (CLOCK_THREAD_CPUTIME_ID:
 * time the process waits for a core on a shared machine does not count; the least is the
 * steadiest estimate, as load only ever adds time).
 */
#define _POSIX_C_SOURCE 200112L

#include "../runtimes/c/lsqi_runtime.h"

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#define ROUNDS 21

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Prints "name least median rounds calls" of the n round times t. */
static void print_figure(const char *name, double *t, int n, long calls) {
    qsort(t, (size_t)n, sizeof *t, cmp);
    printf("%s %.6g %.6g %d %ld\n", name, t[0], t[n / 2], n, calls);
}

static void die(const lsqi_error *err) {
    fprintf(stderr, "lsqi-bench: %s\n", err->message);
    exit(2);
}

/* A sink the compiler cannot see through, so the timed calls are not optimized away. */
volatile double sink;

static void time_apply(const char *name, const lsqi_transition *tr, const double *in,
                       double *out, double *work, int with_diagnostics, long calls) {
    const lsqi_transition_info *info = lsqi_transition_describe(tr);
    lsqi_diagnostics d;
    double t[ROUNDS];
    for (int r = 0; r < ROUNDS; ++r) {
        double t0 = now();
        for (long i = 0; i < calls; ++i) {
            lsqi_transition_apply(tr, in, in + info->source_modes, out, out + info->target_modes,
                                  work, with_diagnostics ? &d : NULL, NULL);
            sink = out[0];
        }
        t[r] = (now() - t0) / (double)calls;
    }
    print_figure(name, t, ROUNDS, calls);
}

int main(int argc, char **argv) {
    if (argc != 4) {
        fputs("usage: lsqi-bench TABLE FROM TO < state\n", stderr);
        return 2;
    }
    lsqi_error err;
    lsqi_table *table = NULL;
    double t[ROUNDS];
    for (int r = 0; r < ROUNDS; ++r) {
        double t0 = now();
        if (lsqi_table_open(argv[1], &table, &err) != LSQI_OK) die(&err);
        t[r] = now() - t0;
        if (r + 1 < ROUNDS) lsqi_table_close(table);
    }
    print_figure("open", t, ROUNDS, 1);
    lsqi_transition *tr = NULL;
    const long forms = 200;
    for (int r = 0; r < ROUNDS; ++r) {
        double t0 = now();
        for (long i = 0; i < forms; ++i) {
            lsqi_transition_free(tr);
            if (lsqi_transition_new(table, argv[2], argv[3], LSQI_METHOD_LSQI, NULL, &tr, &err) !=
                LSQI_OK)
                die(&err);
        }
        t[r] = (now() - t0) / (double)forms;
    }
    print_figure("form", t, ROUNDS, forms);
    lsqi_transition *pinv = NULL;
    if (lsqi_transition_new(table, argv[2], argv[3], LSQI_METHOD_PINV, NULL, &pinv, &err) !=
        LSQI_OK)
        die(&err);
    lsqi_table_close(table);

    const lsqi_transition_info *info = lsqi_transition_describe(tr);
    int ks = info->source_modes, kd = info->target_modes;
    double *in = malloc((size_t)2 * ks * sizeof *in), *out = malloc((size_t)2 * kd * sizeof *out);
    double *work = malloc((size_t)info->workspace_size * sizeof *work);
    if (in == NULL || out == NULL || work == NULL) return 3;
    for (int i = 0; i < 2 * ks; ++i)
        if (scanf("%lf", &in[i]) != 1) {
            fprintf(stderr, "lsqi-bench: expected %d numbers on stdin\n", 2 * ks);
            return 2;
        }
    lsqi_diagnostics d;
    if (lsqi_transition_apply(tr, in, in + ks, out, out + kd, work, &d, &err) != LSQI_OK) die(&err);
    const long calls = 20000;
    time_apply("apply_lsqi", tr, in, out, work, 1, calls);
    time_apply("apply_lsqi_no_diagnostics", tr, in, out, work, 0, calls);
    time_apply("apply_pinv", pinv, in, out, work, 1, calls);
    printf("iterations %d %d\n", d.displacement_iterations, d.velocity_iterations);
    free(in);
    free(out);
    free(work);
    lsqi_transition_free(tr);
    lsqi_transition_free(pinv);
    return 0;
}
