/*
 * lsqi-transition TABLE FROM TO [METHOD]: carry states across one transition, from a shell.
 *
 * Reads states from stdin, one per line: 2 k_src numbers, eta then eta_dot (blank lines are
 * skipped).  Writes one line per state: 2 k_dst numbers, the new eta then eta_dot, each with
 * %.17g, so the output can be compared with the Python runtime's digit for digit.  METHOD is
 * lsqi (the default), pinv, direct or zero; the energy retention is the one the table plans
 * (1 for a pair it does not plan).
 *
 * Exit status: 0 success; 2 bad usage, a table that cannot be used, or a bad input line (the
 * message names the line; nothing more is written); 3 a failure of the computation.
 *
 * An example of the runtime's use: open, form once, apply per state with one workspace.
 */
#include "lsqi_runtime.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char USAGE[] = "usage: lsqi-transition TABLE FROM TO [METHOD]\n"
                            "  reads lines of 2k numbers (eta, then eta_dot) from stdin and\n"
                            "  writes the new eta and eta_dot, one line per state\n"
                            "  METHOD: lsqi (default), pinv, direct, zero\n";

/* One line of stdin of any length, without its newline, in *buf (grown as needed); 0 at EOF. */
static int read_line(char **buf, size_t *cap) {
    size_t n = 0;
    int ch;
    while ((ch = getchar()) != EOF && ch != '\n') {
        if (n + 2 > *cap) {
            size_t grown = *cap ? 2 * *cap : 256;
            char *p = realloc(*buf, grown);
            if (p == NULL) return -1;
            *buf = p;
            *cap = grown;
        }
        (*buf)[n++] = (char)ch;
    }
    if (ch == EOF && n == 0) return 0;
    if (*buf == NULL && (*buf = malloc(*cap = 1)) == NULL) return -1;
    (*buf)[n] = '\0';
    return 1;
}

/* Parses up to `want` numbers of `line` into v; returns how many the line holds (stops at
 * want + 1), or -1 at a word that is not a number (its position in *bad). */
static int parse_numbers(const char *line, double *v, int want, int *bad) {
    const char *p = line;
    int n = 0;
    for (;;) {
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == ',') ++p;
        if (*p == '\0') return n;
        char *end;
        errno = 0;
        double x = strtod(p, &end);
        if (end == p || (*end != '\0' && *end != ' ' && *end != '\t' && *end != '\r' &&
                         *end != ',')) {
            *bad = n + 1;
            return -1;
        }
        if (n < want) v[n] = x;
        if (++n > want) return n;
        p = end;
    }
}

int main(int argc, char **argv) {
    if (argc < 4 || argc > 5) {
        fputs(USAGE, stderr);
        return 2;
    }
    lsqi_error err;
    lsqi_method method = LSQI_METHOD_LSQI;
    if (argc == 5 && lsqi_method_parse(argv[4], &method, &err) != LSQI_OK) {
        fprintf(stderr, "lsqi-transition: %s\n", err.message);
        return 2;
    }
    lsqi_table *table = NULL;
    lsqi_transition *tr = NULL;
    if (lsqi_table_open(argv[1], &table, &err) != LSQI_OK ||
        lsqi_transition_new(table, argv[2], argv[3], method, NULL, &tr, &err) != LSQI_OK) {
        fprintf(stderr, "lsqi-transition: %s (%s)\n", err.message, lsqi_status_name(err.status));
        lsqi_table_close(table);
        return 2;
    }
    lsqi_table_close(table); /* the transition holds what it needs */
    const lsqi_transition_info *info = lsqi_transition_describe(tr);
    int ks = info->source_modes, kd = info->target_modes;
    double *in = malloc((size_t)2 * ks * sizeof *in);
    double *outv = malloc((size_t)2 * kd * sizeof *outv);
    double *work = malloc((size_t)info->workspace_size * sizeof *work);
    char *line = NULL;
    size_t cap = 0;
    int status = 0, got;
    long number = 0;
    if (in == NULL || outv == NULL || work == NULL) {
        fputs("lsqi-transition: out of memory\n", stderr);
        status = 3;
    }
    while (status == 0 && (got = read_line(&line, &cap)) != 0) {
        ++number;
        if (got < 0) {
            fputs("lsqi-transition: out of memory\n", stderr);
            status = 3;
            break;
        }
        int bad = 0, n = parse_numbers(line, in, 2 * ks, &bad);
        if (n == 0) continue;
        if (n < 0) {
            fprintf(stderr, "lsqi-transition: stdin line %ld: word %d is not a number\n", number,
                    bad);
            status = 2;
        } else if (n != 2 * ks) {
            fprintf(stderr,
                    "lsqi-transition: stdin line %ld: expected %d numbers (eta then eta_dot, %d "
                    "modes of '%s'), found %s%d\n",
                    number, 2 * ks, ks, info->from, n > 2 * ks ? "more than " : "",
                    n > 2 * ks ? 2 * ks : n);
            status = 2;
        } else if (lsqi_transition_apply(tr, in, in + ks, outv, outv + kd, work, NULL, &err) !=
                   LSQI_OK) {
            fprintf(stderr, "lsqi-transition: stdin line %ld: %s\n", number, err.message);
            status = err.status == LSQI_E_STATE ? 2 : 3;
        } else {
            for (int i = 0; i < 2 * kd; ++i) printf(i ? " %.17g" : "%.17g", outv[i]);
            putchar('\n');
        }
    }
    if (fflush(stdout) != 0 && status == 0) {
        perror("lsqi-transition: stdout");
        status = 3;
    }
    free(line);
    free(in);
    free(outv);
    free(work);
    lsqi_transition_free(tr);
    return status;
}
