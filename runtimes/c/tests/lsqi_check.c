/*
 * lsqi-check: the C runtime's test driver (tests/test_c_runtime.py runs it).
 *
 *   lsqi-check info TABLE              the models and planned transitions, or the open error
 *   lsqi-check at TABLE TIME...        the model active at each flight time
 *   lsqi-check form TABLE FROM TO METHOD [RHO_V RHO_T]
 *                                      "ok" and the transition's sizes, or the form error
 *   lsqi-check vectors TABLE FILE      apply every case of a test-vector file and compare
 *   lsqi-check threads TABLE FILE N R  apply every case R times from each of N threads at
 *                                      once, sharing the transitions, and compare with one
 *                                      thread bit for bit
 *
 * Errors are printed as "STATUS_NAME: message" and exit 1.
 *
 * Test-vector file (written by tests/test_c_runtime.py from the Python runtime): a first line
 * "lsqi-prep test vectors 1", lines starting with '#' ignored, then one case per line:
 *
 *   FROM TO METHOD RHO_V RHO_T KS KD eta[KS] eta_dot[KS] eta_new[KD] eta_dot_new[KD]
 *   V0 V1 T0 T1 V1/V0 T1/T0 res_disp res_vel mu_disp mu_vel it_disp it_vel case_disp case_vel
 *   scale_eta_new scale_eta_dot_new scale_V0 ... scale_mu_vel        (the 12 numbers above)
 *
 * RHO_V and RHO_T are "-" for the table's planned retention; cases are the Python runtime's
 * names (rigid-only, inactive, active, or the method's name).  The scales are the numbers'
 * rounding-error scales (the computation with every term in absolute value; see the test
 * module): either runtime is within gamma_n = n u / (1 - n u) times the scale of the exact
 * answer, n = m + k_src + k_dst + 8, u = 2^-53.  A number agrees when
 *
 *     |C - Python| <= max(TOL |Python|, 2 gamma_n scale),
 *
 * that is, to 1e-12 relative, or, where double precision does not determine it that far, to
 * what rounding alone can explain.  The new state vectors are compared element by element with
 * the vector's largest magnitude and scale; a scale of 0 or an infinite value asks for
 * equality; iterations and cases must be equal.
 *
 * Built with -DLSQI_COUNT_ALLOC and -Wl,--wrap=malloc,--wrap=calloc,--wrap=realloc, the
 * driver counts the runtime's allocations during apply in "vectors" and fails on any.
 */
#define _POSIX_C_SOURCE 200809L

#include "../lsqi_runtime.h"

#include <float.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TOL 1e-12
#define N_DIAG 12  /* numbers after the states: 10 values and 2 iteration counts */
#define N_SCALE 12 /* scales of the two new state vectors and the 10 values */

/* ------------------------------------------------------------------------------ allocations */
#ifdef LSQI_COUNT_ALLOC
static int counting; /* set only while one thread applies ("vectors") */
static long allocations;
void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t size);
void *__real_realloc(void *p, size_t n);
void *__wrap_malloc(size_t n) {
    if (counting) ++allocations;
    return __real_malloc(n);
}
void *__wrap_calloc(size_t n, size_t size) {
    if (counting) ++allocations;
    return __real_calloc(n, size);
}
void *__wrap_realloc(void *p, size_t n) {
    if (counting) ++allocations;
    return __real_realloc(p, n);
}
#define COUNT(on) (counting = (on))
#else
static const long allocations = -1;
#define COUNT(on) ((void)0)
#endif

static int report(const lsqi_error *err) {
    printf("%s: %s\n", lsqi_status_name(err->status), err->message);
    return 1;
}

/* ------------------------------------------------------------------------------ vector files */
typedef struct {
    long line;
    char from[256], to[256], method[16];
    int planned; /* retention "-": the table's */
    double rho[2];
    int ks, kd;
    double *eta, *eta_dot, *x, *xd; /* input and expected output */
    double diag[N_DIAG];            /* V0 V1 T0 T1 rV rT resD resV muD muV itD itV */
    char case_d[16], case_v[16];
    double scale[N_SCALE];
} vcase;

static void free_cases(vcase *cs, long n) {
    for (long i = 0; i < n; ++i) {
        free(cs[i].eta);
        free(cs[i].x);
    }
    free(cs);
}

/* The next word of the line (strtok_r state in *save), copied into buf; 0 if none fits. */
static int word(char **save, char *buf, size_t size) {
    char *w = strtok_r(NULL, " \t\r\n", save);
    if (w == NULL || strlen(w) >= size) return 0;
    strcpy(buf, w);
    return 1;
}

static int numbers(char **save, double *v, int n) {
    for (int i = 0; i < n; ++i) {
        char *w = strtok_r(NULL, " \t\r\n", save), *end;
        if (w == NULL) return 0;
        v[i] = strtod(w, &end);
        if (*end != '\0') return 0;
    }
    return 1;
}

static int parse_case(char *line, vcase *c) {
    char *save = NULL, rv[64], rt[64], ks[16], kd[16];
    char *first = strtok_r(line, " \t\r\n", &save);
    if (first == NULL || strlen(first) >= sizeof c->from) return 0;
    strcpy(c->from, first);
    if (!(word(&save, c->to, sizeof c->to) && word(&save, c->method, sizeof c->method) &&
          word(&save, rv, sizeof rv) && word(&save, rt, sizeof rt) &&
          word(&save, ks, sizeof ks) && word(&save, kd, sizeof kd)))
        return 0;
    c->ks = atoi(ks);
    c->kd = atoi(kd);
    c->planned = strcmp(rv, "-") == 0;
    c->rho[0] = c->planned ? 1.0 : strtod(rv, NULL);
    c->rho[1] = c->planned ? 1.0 : strtod(rt, NULL);
    if (c->ks < 1 || c->kd < 1) return 0;
    c->eta = malloc((size_t)2 * c->ks * sizeof(double));
    c->x = malloc((size_t)2 * c->kd * sizeof(double));
    if (c->eta == NULL || c->x == NULL) return 0;
    c->eta_dot = c->eta + c->ks;
    c->xd = c->x + c->kd;
    return numbers(&save, c->eta, 2 * c->ks) && numbers(&save, c->x, 2 * c->kd) &&
           numbers(&save, c->diag, N_DIAG) && word(&save, c->case_d, sizeof c->case_d) &&
           word(&save, c->case_v, sizeof c->case_v) && numbers(&save, c->scale, N_SCALE) &&
           strtok_r(NULL, " \t\r\n", &save) == NULL;
}

/* All cases of the file, or NULL with a message on stderr. */
static vcase *read_cases(const char *path, long *count) {
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        perror(path);
        return NULL;
    }
    char *line = NULL;
    size_t cap = 0;
    long n = 0, size = 0, number = 0;
    vcase *cs = NULL;
    int okay = 1;
    while (okay && getline(&line, &cap, f) != -1) {
        ++number;
        if (number == 1) {
            okay = strcmp(line, "lsqi-prep test vectors 1\n") == 0;
            if (!okay) fprintf(stderr, "%s: line 1: expected 'lsqi-prep test vectors 1'\n", path);
            continue;
        }
        if (line[0] == '#' || strspn(line, " \t\r\n") == strlen(line)) continue;
        if (n == size) {
            size = size ? 2 * size : 256;
            vcase *grown = realloc(cs, (size_t)size * sizeof *cs);
            if (grown == NULL) {
                okay = 0;
                break;
            }
            cs = grown;
        }
        vcase *c = &cs[n++];
        memset(c, 0, sizeof *c);
        c->line = number;
        if (!(okay = parse_case(line, c)))
            fprintf(stderr, "%s: line %ld: not a test-vector case\n", path, number);
    }
    free(line);
    fclose(f);
    if (!okay || number == 0) {
        if (number == 0) fprintf(stderr, "%s: empty file\n", path);
        free_cases(cs, n);
        return NULL;
    }
    *count = n;
    return cs;
}

static int same_transition(const vcase *a, const vcase *b) {
    return strcmp(a->from, b->from) == 0 && strcmp(a->to, b->to) == 0 &&
           strcmp(a->method, b->method) == 0 && a->planned == b->planned &&
           (a->planned || (a->rho[0] == b->rho[0] && a->rho[1] == b->rho[1]));
}

static lsqi_status form(const lsqi_table *t, const vcase *c, lsqi_transition **tr,
                        lsqi_error *err) {
    lsqi_method method;
    lsqi_status st = lsqi_method_parse(c->method, &method, err);
    if (st != LSQI_OK) return st;
    return lsqi_transition_new(t, c->from, c->to, method, c->planned ? NULL : c->rho, tr, err);
}

/* ------------------------------------------------------------------------------ comparison */
typedef struct {
    double gamma2;         /* 2 gamma_n of the current case */
    double worst_relative; /* largest |C - Python| / |Python| (state vectors: over the max) */
    double worst_bound;    /* largest |C - Python| / (2 gamma_n scale) */
    long beyond_relative;  /* numbers that differ by more than TOL relative */
    long failures;
} tally;

static void fail_case(tally *t, const vcase *c, const char *what, double a, double e, double sc) {
    if (++t->failures <= 20)
        printf("line %ld (%s -> %s, %s): %s: C %.17g, Python %.17g, rounding bound %.3g\n",
               c->line, c->from, c->to, c->method, what, a, e, t->gamma2 * sc);
}

/* One number: a (C) against e (Python) with rounding scale sc and magnitude `size`. */
static void compare(tally *t, const vcase *c, const char *what, double a, double e, double sc,
                    double size) {
    int exact = sc == 0.0 || isinf(e) || isnan(e);
    double d = fabs(a - e), bound = t->gamma2 * sc;
    if (!exact) {
        if (size > 0.0 && d / size > t->worst_relative) t->worst_relative = d / size;
        if (d / bound > t->worst_bound) t->worst_bound = d / bound;
        t->beyond_relative += d > TOL * size;
    }
    if (exact ? !(a == e) : !(d <= TOL * size || d <= bound)) fail_case(t, c, what, a, e, sc);
}

static void compare_vector(tally *t, const vcase *c, const char *what, const double *a,
                           const double *e, int n, double sc) {
    double size = 0.0;
    for (int i = 0; i < n; ++i) size = fmax(size, fabs(e[i]));
    for (int i = 0; i < n; ++i) {
        char label[48];
        snprintf(label, sizeof label, "%s[%d]", what, i);
        compare(t, c, label, a[i], e[i], sc, size);
    }
}

static const char *case_label(lsqi_case k, const char *method) {
    return k == LSQI_CASE_NONE ? method : lsqi_case_name(k);
}

static void compare_case(tally *t, const vcase *c, const lsqi_transition *tr, const double *x,
                         const double *xd, const lsqi_diagnostics *d) {
    static const char *const names[N_DIAG] = {
        "potential_before",      "potential_after",         "kinetic_before",
        "kinetic_after",         "potential_ratio",         "kinetic_ratio",
        "displacement_residual", "velocity_residual",       "displacement_multiplier",
        "velocity_multiplier",   "displacement_iterations", "velocity_iterations"};
    double got[N_DIAG] = {d->potential_before,
                          d->potential_after,
                          d->kinetic_before,
                          d->kinetic_after,
                          d->potential_ratio,
                          d->kinetic_ratio,
                          d->displacement_residual,
                          d->velocity_residual,
                          d->displacement_multiplier,
                          d->velocity_multiplier,
                          d->displacement_iterations,
                          d->velocity_iterations};
    double n = (double)(lsqi_transition_describe(tr)->n_dofs + c->ks + c->kd + 8);
    double u = DBL_EPSILON / 2;
    t->gamma2 = 2.0 * n * u / (1.0 - n * u);
    compare_vector(t, c, "eta_new", x, c->x, c->kd, c->scale[0]);
    compare_vector(t, c, "eta_dot_new", xd, c->xd, c->kd, c->scale[1]);
    for (int i = 0; i < N_DIAG; ++i)
        compare(t, c, names[i], got[i], c->diag[i], i < 10 ? c->scale[i + 2] : 0.0,
                fabs(c->diag[i]));
    const char *cd = case_label(d->displacement_case, c->method);
    const char *cv = case_label(d->velocity_case, c->method);
    if (strcmp(cd, c->case_d) != 0 || strcmp(cv, c->case_v) != 0) {
        if (++t->failures <= 20)
            printf("line %ld (%s -> %s, %s): cases: C %s/%s, Python %s/%s\n", c->line, c->from,
                   c->to, c->method, cd, cv, c->case_d, c->case_v);
    }
}

/* The cases of `file` and the table they are for; an exit status other than 0 on failure. */
static int open_cases(const char *table_path, const char *file, lsqi_table **t, vcase **cs,
                      long *n) {
    lsqi_error err;
    if ((*cs = read_cases(file, n)) == NULL) return 2;
    if (lsqi_table_open(table_path, t, &err) == LSQI_OK) return 0;
    free_cases(*cs, *n);
    return report(&err);
}

static int cmd_vectors(const char *table_path, const char *file) {
    long n = 0;
    vcase *cs;
    lsqi_error err;
    lsqi_table *t;
    int opened = open_cases(table_path, file, &t, &cs, &n);
    if (opened != 0) return opened;
    tally tl = {0.0, 0.0, 0.0, 0, 0};
    long formed = 0;
    lsqi_transition *tr = NULL;
    double *buf = NULL;
    int status = 0;
    for (long i = 0; i < n && status == 0; ++i) {
        const vcase *c = &cs[i];
        if (i == 0 || !same_transition(c, &cs[i - 1])) {
            lsqi_transition_free(tr);
            free(buf);
            buf = NULL;
            if (form(t, c, &tr, &err) != LSQI_OK) {
                printf("line %ld: ", c->line);
                status = report(&err);
                break;
            }
            ++formed;
            const lsqi_transition_info *info = lsqi_transition_describe(tr);
            if (info->source_modes != c->ks || info->target_modes != c->kd) {
                printf("line %ld: the transition has %d -> %d modes, the case %d -> %d\n",
                       c->line, info->source_modes, info->target_modes, c->ks, c->kd);
                status = 1;
                break;
            }
            buf = malloc((size_t)(info->workspace_size + 2 * c->kd) * sizeof *buf);
        }
        double *x = buf, *xd = buf + c->kd, *work = buf + 2 * c->kd;
        lsqi_diagnostics d;
        COUNT(1);
        lsqi_status st = lsqi_transition_apply(tr, c->eta, c->eta_dot, x, xd, work, &d, &err);
        COUNT(0);
        if (st != LSQI_OK) {
            printf("line %ld: ", c->line);
            status = report(&err);
            break;
        }
        compare_case(&tl, c, tr, x, xd, &d);
    }
    lsqi_transition_free(tr);
    free(buf);
    lsqi_table_close(t);
    free_cases(cs, n);
    if (status != 0) return status;
    if (allocations > 0) {
        printf("the runtime allocated %ld times during lsqi_transition_apply\n", allocations);
        tl.failures++;
    }
    printf("vectors: %ld cases, %ld transitions formed, worst difference %.3g relative (%ld "
           "number(s) beyond %g, all within %.3g of their rounding bound), allocations during "
           "apply %s, %ld failure(s)\n",
           n, formed, tl.worst_relative, tl.beyond_relative, TOL, tl.worst_bound,
           allocations < 0 ? "not counted" : allocations == 0 ? "0" : "some", tl.failures);
    return tl.failures ? 1 : 0;
}

/* ------------------------------------------------------------------------------ threads */
typedef struct {
    const vcase *cases;
    long n;
    lsqi_transition *const *trs; /* per case, shared by every thread */
    const double *serial;        /* per case 2 kd results of one thread */
    int max_k, max_work, rounds;
    long mismatches, errors;
} job;

static void run_cases(job *jb, double *outs /* NULL: compare with jb->serial */) {
    size_t stride = 2 * (size_t)jb->max_k;
    double *buf = malloc((stride + (size_t)jb->max_work) * sizeof *buf);
    if (buf == NULL) {
        jb->errors++;
        return;
    }
    for (int round = 0; round < jb->rounds; ++round)
        for (long i = 0; i < jb->n; ++i) {
            const vcase *c = &jb->cases[i];
            lsqi_diagnostics d;
            if (lsqi_transition_apply(jb->trs[i], c->eta, c->eta_dot, buf, buf + c->kd,
                                      buf + stride, &d, NULL) != LSQI_OK) {
                jb->errors++;
                continue;
            }
            double *ref = outs != NULL ? outs + i * stride : (double *)jb->serial + i * stride;
            if (outs != NULL)
                memcpy(ref, buf, 2 * (size_t)c->kd * sizeof *buf);
            else if (memcmp(ref, buf, 2 * (size_t)c->kd * sizeof *buf) != 0)
                jb->mismatches++;
        }
    free(buf);
}

static void *thread_main(void *arg) {
    run_cases(arg, NULL);
    return NULL;
}

static int cmd_threads(const char *table_path, const char *file, int n_threads, int rounds) {
    long n = 0;
    vcase *cs;
    lsqi_error err;
    lsqi_table *t;
    int opened = open_cases(table_path, file, &t, &cs, &n);
    if (opened != 0) return opened;
    lsqi_transition **trs = calloc((size_t)n, sizeof *trs);
    int status = 0, max_k = 1, max_work = 1;
    long formed = 0;
    for (long i = 0; trs != NULL && i < n && status == 0; ++i) {
        if (i > 0 && same_transition(&cs[i], &cs[i - 1])) {
            trs[i] = trs[i - 1];
            continue;
        }
        if (form(t, &cs[i], &trs[i], &err) != LSQI_OK) {
            status = report(&err);
            break;
        }
        ++formed;
        const lsqi_transition_info *info = lsqi_transition_describe(trs[i]);
        max_k = info->target_modes > max_k ? info->target_modes : max_k;
        max_work = info->workspace_size > max_work ? info->workspace_size : max_work;
    }
    lsqi_table_close(t); /* transitions outlive their table */
    double *serial = status == 0 ? malloc((size_t)n * 2 * max_k * sizeof *serial) : NULL;
    if (status == 0 && (trs == NULL || serial == NULL)) status = 2;
    long mismatches = 0, errors = 0;
    if (status == 0) {
        job base = {cs, n, trs, serial, max_k, max_work, 1, 0, 0};
        run_cases(&base, serial);
        base.rounds = rounds;
        job *jobs = calloc((size_t)n_threads, sizeof *jobs);
        pthread_t *ids = calloc((size_t)n_threads, sizeof *ids);
        int started = 0;
        for (; jobs != NULL && ids != NULL && started < n_threads; ++started) {
            jobs[started] = base;
            if (pthread_create(&ids[started], NULL, thread_main, &jobs[started]) != 0) break;
        }
        for (int i = 0; i < started; ++i) {
            pthread_join(ids[i], NULL);
            mismatches += jobs[i].mismatches;
            errors += jobs[i].errors;
        }
        if (started != n_threads) status = 2;
        errors += base.errors;
        free(jobs);
        free(ids);
        printf("threads: %d threads x %ld cases x %d round(s) on %ld shared transitions: %ld "
               "result(s) differ from one thread's, %ld error(s)\n",
               started, n, rounds, formed, mismatches, errors);
    }
    for (long i = 0; trs != NULL && i < n; ++i)
        if (i == 0 || trs[i] != trs[i - 1]) lsqi_transition_free(trs[i]);
    free(trs);
    free(serial);
    free_cases(cs, n);
    return status ? status : (mismatches || errors) ? 1 : 0;
}

/* ------------------------------------------------------------------------------ the rest */
static int cmd_info(const char *path) {
    lsqi_error err;
    lsqi_table *t;
    if (lsqi_table_open(path, &t, &err) != LSQI_OK) return report(&err);
    printf("version %s\n", lsqi_table_format_version(t));
    for (int i = 0; i < lsqi_table_model_count(t); ++i) {
        const lsqi_model *m = lsqi_table_model(t, i);
        printf("model %s %.17g %d %d %s\n", m->name, m->time, m->n_modes, m->n_dofs, m->label);
    }
    for (int i = 0; i < lsqi_table_planned_count(t); ++i) {
        const lsqi_planned *p = lsqi_table_planned(t, i);
        double rho[2];
        int planned = lsqi_table_planned_retention(t, p->from, p->to, rho);
        printf("planned %s %s %.17g %.17g %.17g %d %.17g %.17g\n", p->from, p->to,
               p->energy_retention_v, p->energy_retention_t, p->switch_time, planned, rho[0],
               rho[1]);
    }
    lsqi_table_close(t);
    return 0;
}

static int cmd_at(const char *path, int n, char **times) {
    lsqi_error err;
    lsqi_table *t;
    if (lsqi_table_open(path, &t, &err) != LSQI_OK) return report(&err);
    for (int i = 0; i < n; ++i) {
        int at = lsqi_table_model_at(t, strtod(times[i], NULL));
        printf("%s\n", at < 0 ? "-" : lsqi_table_model(t, at)->name);
    }
    lsqi_table_close(t);
    return 0;
}

static int cmd_form(int argc, char **argv) {
    lsqi_error err;
    lsqi_table *t;
    lsqi_method method;
    if (lsqi_table_open(argv[0], &t, &err) != LSQI_OK) return report(&err);
    int status = 0;
    double rho[2];
    if (argc == 6) {
        rho[0] = strtod(argv[4], NULL);
        rho[1] = strtod(argv[5], NULL);
    }
    lsqi_transition *tr = NULL;
    if (lsqi_method_parse(argv[3], &method, &err) != LSQI_OK ||
        lsqi_transition_new(t, argv[1], argv[2], method, argc == 6 ? rho : NULL, &tr, &err) !=
            LSQI_OK) {
        status = report(&err);
    } else {
        const lsqi_transition_info *info = lsqi_transition_describe(tr);
        printf("ok %s %s %s %.17g %.17g %d %d %d %d\n", info->from, info->to,
               lsqi_method_name(info->method), info->energy_retention_v, info->energy_retention_t,
               info->source_modes, info->target_modes, info->n_dofs, info->workspace_size);
    }
    lsqi_transition_free(tr);
    lsqi_table_close(t);
    return status;
}

int main(int argc, char **argv) {
    if (argc == 3 && strcmp(argv[1], "info") == 0) return cmd_info(argv[2]);
    if (argc >= 3 && strcmp(argv[1], "at") == 0) return cmd_at(argv[2], argc - 3, argv + 3);
    if ((argc == 6 || argc == 8) && strcmp(argv[1], "form") == 0)
        return cmd_form(argc - 2, argv + 2);
    if (argc == 4 && strcmp(argv[1], "vectors") == 0) return cmd_vectors(argv[2], argv[3]);
    if (argc == 6 && strcmp(argv[1], "threads") == 0 && atoi(argv[4]) > 0 && atoi(argv[5]) > 0)
        return cmd_threads(argv[2], argv[3], atoi(argv[4]), atoi(argv[5]));
    fputs("usage: lsqi-check info TABLE | at TABLE TIME... | form TABLE FROM TO METHOD [RHO_V "
          "RHO_T] | vectors TABLE FILE | threads TABLE FILE N R\n",
          stderr);
    return 2;
}
