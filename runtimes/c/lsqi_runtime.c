/*
 * lsqi_runtime.c - the reference C runtime for lsqi-prep lookup tables (see lsqi_runtime.h and
 * schemas/runtime-guide.md).  C99 and the HDF5 C library only.
 *
 * Three parts: reading a table (the only code that calls HDF5), forming a transition (all
 * allocation happens here), and applying it (no allocation, no shared mutable state).  The
 * root-find is the one of lsqi_prep/lsqi.py, operation for operation, so that the two runtimes
 * take the same steps and agree to rounding.
 */
#include "lsqi_runtime.h"

#include <errno.h>
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <hdf5.h>

/* Root-find constants (guide section 4; lsqi_prep/lsqi.py RTOL and _ULPS). */
#define RTOL 1e-12
#define ULPS 4.0

/* ------------------------------------------------------------------------------------------ */
/* Errors                                                                                     */

static const char *const STATUS_NAMES[] = {
    "LSQI_OK",       "LSQI_E_ARGUMENT", "LSQI_E_IO",          "LSQI_E_FORMAT", "LSQI_E_VERSION",
    "LSQI_E_LAYOUT", "LSQI_E_CHECKSUM", "LSQI_E_MODEL",       "LSQI_E_DOFS",   "LSQI_E_MODES",
    "LSQI_E_STATE",  "LSQI_E_CONVERGENCE", "LSQI_E_MEMORY",
};

const char *lsqi_status_name(lsqi_status status) {
    if ((int)status < 0 || (size_t)status >= sizeof STATUS_NAMES / sizeof STATUS_NAMES[0])
        return "unknown status";
    return STATUS_NAMES[status];
}

static lsqi_status fail(lsqi_error *err, lsqi_status status, const char *fmt, ...) {
    if (err != NULL) {
        va_list ap;
        va_start(ap, fmt);
        err->status = status;
        vsnprintf(err->message, sizeof err->message, fmt, ap);
        va_end(ap);
    }
    return status;
}

static lsqi_status ok(lsqi_error *err) {
    if (err != NULL) {
        err->status = LSQI_OK;
        err->message[0] = '\0';
    }
    return LSQI_OK;
}

static char *copy_string(const char *s) {
    size_t n = strlen(s) + 1;
    char *out = malloc(n);
    if (out != NULL) memcpy(out, s, n);
    return out;
}

/* ------------------------------------------------------------------------------------------ */
/* The table in memory                                                                        */

typedef struct {
    double *U; /* m x k */
    double *c; /* k */
    double *s; /* k */
    double *X; /* k x k */
} factor_set;

typedef struct {
    lsqi_model info;  /* the public part; name and label point to the strings below */
    char *name, *label;
    int64_t *dofs;    /* m x 2: (point id, component) */
    double *shapes;   /* m x k */
    double *omega;    /* k */
    /* The rows a transition from this model reads: dofs/shapes, then transfer_dofs/
     * transfer_shapes (format 1.1; the targets' fit DOFs it does not fit on itself). */
    int n_src;
    int64_t *src_dofs; /* n_src x 2 */
    double *src_shapes; /* n_src x k */
    factor_set displacement, velocity;
} model;

struct lsqi_table {
    char *path;
    char *version;
    int n_models;
    model *models;
    int n_planned;
    lsqi_planned *planned;
};

static void free_model(model *md) {
    free(md->name);
    free(md->label);
    if (md->src_dofs != md->dofs) free(md->src_dofs);
    if (md->src_shapes != md->shapes) free(md->src_shapes);
    free(md->dofs);
    free(md->shapes);
    free(md->omega);
    factor_set *sets[2] = {&md->displacement, &md->velocity};
    for (int i = 0; i < 2; ++i) {
        free(sets[i]->U);
        free(sets[i]->c);
        free(sets[i]->s);
        free(sets[i]->X);
    }
}

void lsqi_table_close(lsqi_table *table) {
    if (table == NULL) return;
    for (int i = 0; table->models != NULL && i < table->n_models; ++i)
        free_model(&table->models[i]);
    free(table->models);
    free(table->planned);
    free(table->version);
    free(table->path);
    free(table);
}

const char *lsqi_table_path(const lsqi_table *table) { return table->path; }
const char *lsqi_table_format_version(const lsqi_table *table) { return table->version; }
int lsqi_table_model_count(const lsqi_table *table) { return table->n_models; }
int lsqi_table_planned_count(const lsqi_table *table) { return table->n_planned; }

const lsqi_model *lsqi_table_model(const lsqi_table *table, int index) {
    if (index < 0 || index >= table->n_models) return NULL;
    return &table->models[index].info;
}

const lsqi_planned *lsqi_table_planned(const lsqi_table *table, int index) {
    if (index < 0 || index >= table->n_planned) return NULL;
    return &table->planned[index];
}

int lsqi_table_find_model(const lsqi_table *table, const char *name) {
    if (name == NULL) return -1;
    for (int i = 0; i < table->n_models; ++i)
        if (strcmp(table->models[i].name, name) == 0) return i;
    return -1;
}

int lsqi_table_planned_retention(const lsqi_table *table, const char *from, const char *to,
                                 double rho[2]) {
    int a = lsqi_table_find_model(table, from), b = lsqi_table_find_model(table, to);
    if (a < 0 || b < 0) return -1;
    for (int i = 0; i < table->n_planned; ++i) {
        const lsqi_planned *p = &table->planned[i];
        if (p->from_index == a && p->to_index == b) {
            rho[0] = p->energy_retention_v;
            rho[1] = p->energy_retention_t;
            return 1;
        }
    }
    rho[0] = rho[1] = 1.0;
    return 0;
}

int lsqi_table_model_at(const lsqi_table *table, double time) {
    if (isnan(time)) return -1;
    /* The last model whose time is <= time (times are non-decreasing): binary search. */
    int lo = 0, hi = table->n_models; /* answer in [lo - 1, hi) */
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (table->models[mid].info.time <= time)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo > 0 ? lo - 1 : 0;
}

/* ------------------------------------------------------------------------------------------ */
/* Reading (guide section 0): the only code that calls HDF5                                    */

typedef enum { KIND_F64, KIND_I64, KIND_STRING } kind;

typedef struct {
    const char *path; /* the file, for messages */
    hid_t file;
    hid_t dxpl;       /* transfer list with checksum verification on */
    lsqi_error *err;
} reader;

static const char *kind_name(kind k) {
    return k == KIND_F64 ? "float64 (little-endian)"
           : k == KIND_I64 ? "int64 (little-endian)"
                           : "a fixed-length ASCII string";
}

/* Does the type match the format's type for `k`?  Strings: fixed-length ASCII. */
static int type_matches(hid_t type, kind k) {
    H5T_class_t cls = H5Tget_class(type);
    if (k == KIND_STRING)
        return cls == H5T_STRING && H5Tis_variable_str(type) == 0 &&
               H5Tget_cset(type) == H5T_CSET_ASCII;
    if (H5Tget_size(type) != 8 || H5Tget_order(type) != H5T_ORDER_LE) return 0;
    if (k == KIND_F64) return cls == H5T_FLOAT;
    return cls == H5T_INTEGER && H5Tget_sign(type) == H5T_SGN_2;
}

static int has_fletcher32(hid_t ds) {
    hid_t dcpl = H5Dget_create_plist(ds);
    if (dcpl < 0) return 0;
    int found = 0, n = H5Pget_nfilters(dcpl);
    for (int i = 0; i < n && !found; ++i) {
        unsigned flags = 0;
        size_t nelmts = 0;
        H5Z_filter_t id = H5Pget_filter2(dcpl, (unsigned)i, &flags, &nelmts, NULL, 0, NULL, NULL);
        found = id == H5Z_FILTER_FLETCHER32;
    }
    H5Pclose(dcpl);
    return found;
}

/* Copies NUL-padded fixed-length text of `size` bytes into a new NUL-terminated string. */
static char *fixed_string(const char *raw, size_t size) {
    size_t n = size;
    while (n > 0 && raw[n - 1] == '\0') --n;
    char *out = malloc(n + 1);
    if (out == NULL) return NULL;
    memcpy(out, raw, n);
    out[n] = '\0';
    return out;
}

/* Reads the scalar string attribute `name` of the root group; failures get `status` and a
 * message that starts with `prefix`. */
static lsqi_status read_root_string(reader *r, const char *name, lsqi_status status,
                                    const char *prefix, char **out) {
    *out = NULL;
    if (H5Aexists(r->file, name) <= 0)
        return fail(r->err, status, "%s: %sroot attribute '%s' is missing", r->path, prefix, name);
    hid_t attr = H5Aopen(r->file, name, H5P_DEFAULT);
    hid_t type = attr < 0 ? -1 : H5Aget_type(attr);
    hid_t space = attr < 0 ? -1 : H5Aget_space(attr);
    lsqi_status st = LSQI_OK;
    char *raw = NULL;
    if (type < 0 || space < 0) {
        st = fail(r->err, status, "%s: %sroot attribute '%s' cannot be read", r->path, prefix,
                  name);
    } else if (!type_matches(type, KIND_STRING) ||
               H5Sget_simple_extent_type(space) != H5S_SCALAR) {
        st = fail(r->err, status,
                  "%s: %sroot attribute '%s': expected a scalar fixed-length ASCII string "
                  "(format 1 stores no variable-length strings)",
                  r->path, prefix, name);
    } else if ((raw = calloc(H5Tget_size(type) + 1, 1)) == NULL) {
        st = fail(r->err, LSQI_E_MEMORY, "%s: out of memory", r->path);
    } else if (H5Aread(attr, type, raw) < 0) {
        st = fail(r->err, status, "%s: %sroot attribute '%s' cannot be read", r->path, prefix,
                  name);
    } else if ((*out = fixed_string(raw, H5Tget_size(type))) == NULL) {
        st = fail(r->err, LSQI_E_MEMORY, "%s: out of memory", r->path);
    }
    free(raw);
    if (space >= 0) H5Sclose(space);
    if (type >= 0) H5Tclose(type);
    if (attr >= 0) H5Aclose(attr);
    return st;
}

/*
 * Reads the dataset `where` of kind `k` and rank `rank`.  want[i] >= 0 is the required extent
 * of dimension i (-1: any, reported in got[i]).  Numbers come back as a malloc'ed array of
 * double or int64_t, strings as an array of malloc'ed NUL-terminated strings (char **).
 * Checks, in order: present, type, shape, fletcher32, readable (checksum verified).
 */
static lsqi_status read_dataset(reader *r, const char *where, kind k, int rank,
                                const long want[2], long got[2], void **out) {
    *out = NULL;
    hid_t ds = H5Dopen2(r->file, where, H5P_DEFAULT);
    if (ds < 0)
        return fail(r->err, LSQI_E_LAYOUT, "%s: %s: required dataset is missing", r->path, where);
    hid_t type = H5Dget_type(ds), space = H5Dget_space(ds);
    lsqi_status st = LSQI_OK;
    hsize_t dims[H5S_MAX_RANK] = {0};
    int nd = space < 0 ? -1 : H5Sget_simple_extent_ndims(space);
    if (type < 0 || nd < 0) {
        st = fail(r->err, LSQI_E_LAYOUT, "%s: %s: cannot read the type or shape", r->path, where);
        goto done;
    }
    if (!type_matches(type, k)) {
        st = fail(r->err, LSQI_E_LAYOUT, "%s: %s: expected %s", r->path, where, kind_name(k));
        goto done;
    }
    H5Sget_simple_extent_dims(space, dims, NULL);
    int shape_ok = nd == rank;
    for (int i = 0; shape_ok && i < rank; ++i)
        shape_ok = dims[i] <= (hsize_t)INT_MAX && (want[i] < 0 || dims[i] == (hsize_t)want[i]);
    if (!shape_ok) {
        char exp[64], fnd[96];
        int n = 0;
        for (int i = 0; i < rank; ++i)
            n += snprintf(exp + n, sizeof exp - (size_t)n, want[i] < 0 ? "%s*" : "%s%ld",
                          i ? ", " : "", want[i]);
        n = 0;
        for (int i = 0; i < nd && n < (int)sizeof fnd - 24; ++i)
            n += snprintf(fnd + n, sizeof fnd - (size_t)n, "%s%llu", i ? ", " : "",
                          (unsigned long long)dims[i]);
        if (nd == 0) snprintf(fnd, sizeof fnd, "a scalar");
        st = fail(r->err, LSQI_E_LAYOUT, "%s: %s: expected shape (%s), found (%s)", r->path, where,
                  exp, fnd);
        goto done;
    }
    if (!has_fletcher32(ds)) {
        st = fail(r->err, LSQI_E_CHECKSUM,
                  "%s: %s: has no fletcher32 checksum filter; format 1 requires one on every "
                  "dataset, and an unchecked dataset could return corrupted numbers",
                  r->path, where);
        goto done;
    }
    size_t count = 1;
    for (int i = 0; i < rank; ++i) {
        got[i] = (long)dims[i];
        count *= (size_t)dims[i];
    }
    size_t item = k == KIND_STRING ? H5Tget_size(type) : 8;
    char *raw = malloc(count * item + 1);
    if (raw == NULL) {
        st = fail(r->err, LSQI_E_MEMORY, "%s: %s: out of memory", r->path, where);
        goto done;
    }
    hid_t mem = k == KIND_F64 ? H5T_NATIVE_DOUBLE : k == KIND_I64 ? H5T_NATIVE_INT64 : type;
    if (count > 0 && H5Dread(ds, mem, H5S_ALL, H5S_ALL, r->dxpl, raw) < 0) {
        free(raw);
        st = fail(r->err, LSQI_E_CHECKSUM,
                  "%s: %s: cannot be read: its fletcher32 checksum does not match or a filter "
                  "failed (corrupted file?)",
                  r->path, where);
        goto done;
    }
    if (k != KIND_STRING) {
        *out = raw;
        goto done;
    }
    char **strings = calloc(count ? count : 1, sizeof *strings);
    for (size_t i = 0; strings != NULL && i < count; ++i) {
        if ((strings[i] = fixed_string(raw + i * item, item)) == NULL) {
            for (size_t j = 0; j < i; ++j) free(strings[j]);
            free(strings);
            strings = NULL;
        }
    }
    free(raw);
    if (strings == NULL)
        st = fail(r->err, LSQI_E_MEMORY, "%s: %s: out of memory", r->path, where);
    *out = strings;
done:
    if (space >= 0) H5Sclose(space);
    if (type >= 0) H5Tclose(type);
    H5Dclose(ds);
    return st;
}

static void free_strings(char **s, long n) {
    for (long i = 0; s != NULL && i < n; ++i) free(s[i]);
    free(s);
}

static lsqi_status read_vector(reader *r, const char *where, kind k, long n, long *got,
                               void **out) {
    long want[2] = {n, -1}, g[2] = {0, 0};
    lsqi_status st = read_dataset(r, where, k, 1, want, g, out);
    if (got != NULL) *got = g[0];
    return st;
}

static lsqi_status read_matrix(reader *r, const char *where, long rows, long cols, long got[2],
                               void **out) {
    long want[2] = {rows, cols};
    return read_dataset(r, where, KIND_F64, 2, want, got, out);
}

static lsqi_status read_factor_set(reader *r, const char *group, long m, long k, factor_set *f) {
    char where[320];
    long got[2];
    lsqi_status st;
    snprintf(where, sizeof where, "%s/U", group);
    if ((st = read_matrix(r, where, m, k, got, (void **)&f->U)) != LSQI_OK) return st;
    snprintf(where, sizeof where, "%s/c", group);
    if ((st = read_vector(r, where, KIND_F64, k, NULL, (void **)&f->c)) != LSQI_OK) return st;
    snprintf(where, sizeof where, "%s/s", group);
    if ((st = read_vector(r, where, KIND_F64, k, NULL, (void **)&f->s)) != LSQI_OK) return st;
    snprintf(where, sizeof where, "%s/X", group);
    return read_matrix(r, where, k, k, got, (void **)&f->X);
}

/*
 * The optional transfer rows of /models/<name> (format 1.1): where transitions from the model
 * read its shapes beyond its own fit rows.  src_dofs/src_shapes are the fit rows followed by
 * them (or the fit rows themselves when the table has none).
 */
static lsqi_status read_transfer_rows(reader *r, const char *group, long m, long k, model *md) {
    char where[320];
    md->n_src = (int)m;
    md->src_dofs = md->dofs;
    md->src_shapes = md->shapes;
    snprintf(where, sizeof where, "%s/transfer_dofs", group);
    if (H5Lexists(r->file, where, H5P_DEFAULT) <= 0) return LSQI_OK;
    long want[2] = {-1, 2}, got[2] = {0, 0};
    int64_t *tdofs = NULL;
    double *tshapes = NULL;
    lsqi_status st = read_dataset(r, where, KIND_I64, 2, want, got, (void **)&tdofs);
    long t = got[0];
    if (st == LSQI_OK) {
        snprintf(where, sizeof where, "%s/transfer_shapes", group);
        st = read_matrix(r, where, t, k, got, (void **)&tshapes);
    }
    int64_t *d = NULL;
    double *sh = NULL;
    if (st == LSQI_OK) {
        d = malloc((size_t)(m + t) * 2 * sizeof *d);
        sh = malloc((size_t)(m + t) * (size_t)k * sizeof *sh);
        if (d == NULL || sh == NULL) st = fail(r->err, LSQI_E_MEMORY, "%s: out of memory", r->path);
    }
    if (st == LSQI_OK) {
        memcpy(d, md->dofs, (size_t)m * 2 * sizeof *d);
        memcpy(d + 2 * m, tdofs, (size_t)t * 2 * sizeof *d);
        memcpy(sh, md->shapes, (size_t)m * (size_t)k * sizeof *sh);
        memcpy(sh + (size_t)m * k, tshapes, (size_t)t * (size_t)k * sizeof *sh);
        md->n_src = (int)(m + t);
        md->src_dofs = d;
        md->src_shapes = sh;
        d = NULL;
        sh = NULL;
    }
    free(d);
    free(sh);
    free(tdofs);
    free(tshapes);
    return st;
}

/* Reads /models/<name>: dofs fix m, omega fixes k, and every other member must agree. */
static lsqi_status read_model(reader *r, model *md) {
    char group[300], where[320];
    long got[2] = {0, 0}, k = 0;
    lsqi_status st;
    snprintf(group, sizeof group, "/models/%s", md->name);
    long want_dofs[2] = {-1, 2};
    snprintf(where, sizeof where, "%s/dofs", group);
    if ((st = read_dataset(r, where, KIND_I64, 2, want_dofs, got, (void **)&md->dofs)) != LSQI_OK)
        return st;
    long m = got[0];
    snprintf(where, sizeof where, "%s/omega", group);
    if ((st = read_vector(r, where, KIND_F64, -1, &k, (void **)&md->omega)) != LSQI_OK) return st;
    if (m < 1 || k < 1 || m < k)
        return fail(r->err, LSQI_E_LAYOUT,
                    "%s: %s: expected at least as many DOFs as modes, and one of each; found %ld "
                    "DOFs (dofs) and %ld modes (omega)",
                    r->path, group, m, k);
    snprintf(where, sizeof where, "%s/shapes", group);
    if ((st = read_matrix(r, where, m, k, got, (void **)&md->shapes)) != LSQI_OK) return st;
    snprintf(where, sizeof where, "%s/displacement", group);
    if ((st = read_factor_set(r, where, m, k, &md->displacement)) != LSQI_OK) return st;
    snprintf(where, sizeof where, "%s/velocity", group);
    if ((st = read_factor_set(r, where, m, k, &md->velocity)) != LSQI_OK) return st;
    md->info.n_dofs = (int)m;
    md->info.n_modes = (int)k;
    return read_transfer_rows(r, group, m, k, md);
}

/* Three dot-separated decimal integers and nothing else; *major saturates at INT_MAX. */
static int parse_version(const char *text, int *major) {
    const char *p = text;
    long value = 0;
    for (int part = 0; part < 3; ++part) {
        if (part > 0 && *p++ != '.') return 0;
        if (*p < '0' || *p > '9') return 0;
        for (; *p >= '0' && *p <= '9'; ++p)
            if (part == 0 && value < INT_MAX) value = value * 10 + (*p - '0');
    }
    *major = value < INT_MAX ? (int)value : INT_MAX;
    return *p == '\0';
}

static lsqi_status read_identity(reader *r, lsqi_table *t) {
    char *format = NULL;
    lsqi_status st = read_root_string(r, "format", LSQI_E_FORMAT,
                                      "not an " LSQI_FORMAT_NAME " file: ", &format);
    if (st != LSQI_OK) return st;
    int same = strcmp(format, LSQI_FORMAT_NAME) == 0;
    if (!same)
        st = fail(r->err, LSQI_E_FORMAT, "%s: not an %s file (root attribute 'format' is '%.100s')",
                  r->path, LSQI_FORMAT_NAME, format);
    free(format);
    if (!same) return st;
    if ((st = read_root_string(r, "format_version", LSQI_E_VERSION, "", &t->version)) != LSQI_OK)
        return st;
    int major = 0;
    if (!parse_version(t->version, &major))
        return fail(r->err, LSQI_E_VERSION,
                    "%s: format version '%.100s' is not of the form MAJOR.MINOR.PATCH (three "
                    "dot-separated integers; this reader supports %d.x.y)",
                    r->path, t->version, LSQI_FORMAT_MAJOR);
    if (major != LSQI_FORMAT_MAJOR)
        return fail(r->err, LSQI_E_VERSION,
                    "%s: format version %.100s is not supported; this reader supports %d.x.y",
                    r->path, t->version, LSQI_FORMAT_MAJOR);
    return LSQI_OK;
}

static lsqi_status read_index(reader *r, lsqi_table *t) {
    char **names = NULL, **labels = NULL, **from = NULL, **to = NULL;
    double *times = NULL, *rho_v = NULL, *rho_t = NULL;
    long n = 0, nt = 0;
    lsqi_status st = read_vector(r, "/model_names", KIND_STRING, -1, &n, (void **)&names);
    if (st == LSQI_OK) st = read_vector(r, "/model_times", KIND_F64, n, NULL, (void **)&times);
    if (st == LSQI_OK) st = read_vector(r, "/model_labels", KIND_STRING, n, NULL, (void **)&labels);
    if (st == LSQI_OK)
        st = read_vector(r, "/transitions/from_model", KIND_STRING, -1, &nt, (void **)&from);
    if (st == LSQI_OK)
        st = read_vector(r, "/transitions/to_model", KIND_STRING, nt, NULL, (void **)&to);
    if (st == LSQI_OK)
        st = read_vector(r, "/transitions/energy_retention_v", KIND_F64, nt, NULL,
                         (void **)&rho_v);
    if (st == LSQI_OK)
        st = read_vector(r, "/transitions/energy_retention_t", KIND_F64, nt, NULL,
                         (void **)&rho_t);
    if (st == LSQI_OK && n < 1)
        st = fail(r->err, LSQI_E_LAYOUT, "%s: /model_names: the table holds no models", r->path);
    for (long i = 0; st == LSQI_OK && i < n; ++i) {
        size_t len = strlen(names[i]);
        const char *bad = len == 0 || len > 255                ? "is not 1 to 255 characters"
                          : strchr(names[i], '/') != NULL       ? "contains '/'"
                          : strcmp(names[i], ".") == 0 ||
                                  strcmp(names[i], "..") == 0 ? "is '.' or '..'"
                                                                : NULL;
        for (long j = 0; bad == NULL && j < i; ++j)
            if (strcmp(names[i], names[j]) == 0) bad = "appears twice";
        if (bad != NULL)
            st = fail(r->err, LSQI_E_LAYOUT, "%s: /model_names: entry %ld ('%.100s') %s", r->path,
                      i, names[i], bad);
        else if (!(i == 0 || times[i] >= times[i - 1]))
            st = fail(r->err, LSQI_E_LAYOUT,
                      "%s: /model_times: expected non-decreasing times, found %.17g after %.17g "
                      "(entry %ld)",
                      r->path, times[i], times[i - 1], i);
    }
    if (st == LSQI_OK) {
        t->models = calloc((size_t)n, sizeof *t->models);
        t->planned = calloc(nt ? (size_t)nt : 1, sizeof *t->planned);
        if (t->models == NULL || t->planned == NULL)
            st = fail(r->err, LSQI_E_MEMORY, "%s: out of memory", r->path);
    }
    if (st == LSQI_OK) {
        t->n_models = (int)n;
        for (long i = 0; i < n; ++i) {
            model *md = &t->models[i];
            md->name = names[i];
            md->label = labels[i];
            names[i] = labels[i] = NULL;
            md->info.name = md->name;
            md->info.label = md->label;
            md->info.time = times[i];
        }
        t->n_planned = (int)nt;
        for (long i = 0; st == LSQI_OK && i < nt; ++i) {
            lsqi_planned *p = &t->planned[i];
            p->from_index = lsqi_table_find_model(t, from[i]);
            p->to_index = lsqi_table_find_model(t, to[i]);
            if (p->from_index < 0 || p->to_index < 0) {
                st = fail(r->err, LSQI_E_LAYOUT,
                          "%s: /transitions: entry %ld names model '%.100s', which the table "
                          "does not hold",
                          r->path, i, p->from_index < 0 ? from[i] : to[i]);
                break;
            }
            p->from = t->models[p->from_index].name;
            p->to = t->models[p->to_index].name;
            p->energy_retention_v = rho_v[i];
            p->energy_retention_t = rho_t[i];
            p->switch_time = t->models[p->to_index].info.time;
        }
    }
    free_strings(names, n);
    free_strings(labels, n);
    free_strings(from, nt);
    free_strings(to, nt);
    free(times);
    free(rho_v);
    free(rho_t);
    return st;
}

lsqi_status lsqi_table_open(const char *path, lsqi_table **out, lsqi_error *err) {
    if (out == NULL) return fail(err, LSQI_E_ARGUMENT, "lsqi_table_open: out is NULL");
    *out = NULL;
    if (path == NULL) return fail(err, LSQI_E_ARGUMENT, "lsqi_table_open: path is NULL");
    FILE *probe = fopen(path, "rb");
    if (probe == NULL)
        return fail(err, LSQI_E_IO, "%s: cannot open: %s", path, strerror(errno));
    fclose(probe);

    H5E_auto2_t old_func = NULL;
    void *old_data = NULL;
    H5Eget_auto2(H5E_DEFAULT, &old_func, &old_data);
    H5Eset_auto2(H5E_DEFAULT, NULL, NULL);

    lsqi_status st = LSQI_OK;
    lsqi_table *t = calloc(1, sizeof *t);
    reader r = {path, -1, -1, err};
    if (t == NULL || (t->path = copy_string(path)) == NULL) {
        st = fail(err, LSQI_E_MEMORY, "%s: out of memory", path);
    } else if ((r.file = H5Fopen(path, H5F_ACC_RDONLY, H5P_DEFAULT)) < 0) {
        st = fail(err, LSQI_E_IO, "%s: not an HDF5 file (or cannot be opened by HDF5)", path);
    } else if ((r.dxpl = H5Pcreate(H5P_DATASET_XFER)) < 0 ||
               H5Pset_edc_check(r.dxpl, H5Z_ENABLE_EDC) < 0) {
        st = fail(err, LSQI_E_IO, "%s: cannot set up checksum verification", path);
    } else if ((st = read_identity(&r, t)) == LSQI_OK && (st = read_index(&r, t)) == LSQI_OK) {
        for (int i = 0; st == LSQI_OK && i < t->n_models; ++i) st = read_model(&r, &t->models[i]);
    }
    if (r.dxpl >= 0) H5Pclose(r.dxpl);
    if (r.file >= 0) H5Fclose(r.file);
    H5Eset_auto2(H5E_DEFAULT, old_func, old_data);
    if (st != LSQI_OK) {
        lsqi_table_close(t);
        return st;
    }
    *out = t;
    return ok(err);
}

/* ------------------------------------------------------------------------------------------ */
/* Forming a transition (guide section 2)                                                     */

/* The secular equation's constants for one factor set (lsqi_prep/lsqi.py SecularProblem). */
typedef struct {
    int k, n_elastic;
    const int *elastic;   /* n_elastic column indices with s > 0, ascending */
    const double *gamma;  /* per elastic column: c / s */
    const double *r;      /*                     gamma^2 (phi has its poles at mu = -r) */
    const double *c;      /* per column: c */
    const double *t;      /*             s^2 / c (0 where s = 0): y = beta / (c + mu t) */
    const double *rigid_y; /*            1 / c where s = 0, else 0 */
} secular;

struct lsqi_transition {
    lsqi_transition_info info;
    int ks, kd, m;
    double rho_v, rho_t;
    const double *om2_src; /* ks: omega_src^2 */
    const double *om_dst;  /* kd */
    /* Matrices by columns: */
    const double *Wd, *Wv; /* kd x ks: U^T S_rows of the displacement and velocity sets */
    const double *Xd, *Xv; /* kd x kd */
    const double *P;       /* kd x ks: X_v diag(1/c_v) W_v, the pinv matrix */
    const double *R;       /* rq x (kd + ks): R of [A, S_rows] = Q R, rq = min(m, kd + ks) */
    int rq;
    secular disp, vel;
    void *block;           /* every array above lives in this one allocation */
};

static const char *const METHOD_NAMES[] = {"lsqi", "pinv", "direct", "zero"};
static const char *const CASE_NAMES[] = {"rigid-only", "inactive", "active", "none"};

const char *lsqi_method_name(lsqi_method method) {
    return (unsigned)method < 4 ? METHOD_NAMES[method] : NULL;
}

const char *lsqi_case_name(lsqi_case c) { return (unsigned)c < 4 ? CASE_NAMES[c] : NULL; }

lsqi_status lsqi_method_parse(const char *name, lsqi_method *out, lsqi_error *err) {
    for (int i = 0; name != NULL && i < 4; ++i)
        if (strcmp(name, METHOD_NAMES[i]) == 0) {
            *out = (lsqi_method)i;
            return ok(err);
        }
    return fail(err, LSQI_E_ARGUMENT,
                "method: expected one of lsqi, pinv, direct, zero; found '%.100s'",
                name == NULL ? "(null)" : name);
}

const lsqi_transition_info *lsqi_transition_describe(const lsqi_transition *tr) {
    return &tr->info;
}

void lsqi_transition_free(lsqi_transition *tr) {
    if (tr == NULL) return;
    free(tr->block);
    free(tr);
}

/* Hands out consecutive pieces of one block (doubles first, then ints, then chars). */
typedef struct {
    char *next;
} carver;

static double *carve(carver *cv, size_t n) {
    double *p = (double *)(void *)cv->next;
    cv->next += n * sizeof(double);
    return p;
}

static size_t secular_doubles(int k, int n_el) { return 2 * (size_t)n_el + 3 * (size_t)k; }

static void secular_init(secular *sp, const factor_set *f, int k, carver *cv, int *elastic) {
    int ne = 0;
    for (int i = 0; i < k; ++i)
        if (f->s[i] > 0.0) elastic[ne++] = i;
    double *gamma = carve(cv, (size_t)ne), *r = carve(cv, (size_t)ne), *c = carve(cv, (size_t)k),
           *t = carve(cv, (size_t)k), *rigid_y = carve(cv, (size_t)k);
    for (int e = 0; e < ne; ++e) {
        gamma[e] = f->c[elastic[e]] / f->s[elastic[e]];
        r[e] = gamma[e] * gamma[e];
    }
    for (int i = 0; i < k; ++i) {
        c[i] = f->c[i];
        t[i] = f->s[i] > 0.0 ? f->s[i] * f->s[i] / f->c[i] : 0.0;
        rigid_y[i] = f->s[i] > 0.0 ? 0.0 : 1.0 / f->c[i];
    }
    *sp = (secular){k, ne, elastic, gamma, r, c, t, rigid_y};
}

static int count_elastic(const factor_set *f, int k) {
    int n = 0;
    for (int i = 0; i < k; ++i) n += f->s[i] > 0.0;
    return n;
}

/* rows[i] = the source row (of its fit and transfer rows) with the target's DOF i;
 * LSQI_E_DOFS names the missing ones. */
static lsqi_status match_dofs(const model *src, const model *dst, int *rows, lsqi_error *err) {
    int ms = src->n_src, md = dst->info.n_dofs, missing = 0;
    char list[200] = "";
    size_t used = 0;
    for (int i = 0; i < md; ++i) {
        int64_t p = dst->dofs[2 * i], c = dst->dofs[2 * i + 1];
        rows[i] = -1;
        /* Tables hold DOFs in the same order when the points are shared: try row i first. */
        if (i < ms && src->src_dofs[2 * i] == p && src->src_dofs[2 * i + 1] == c) {
            rows[i] = i;
            continue;
        }
        for (int j = 0; j < ms; ++j)
            if (src->src_dofs[2 * j] == p && src->src_dofs[2 * j + 1] == c) {
                rows[i] = j;
                break;
            }
        if (rows[i] < 0) {
            if (missing < 10 && used < sizeof list - 48)
                used += (size_t)snprintf(list + used, sizeof list - used, "%s%lld.%lld",
                                         missing ? ", " : "", (long long)p, (long long)c);
            ++missing;
        }
    }
    if (missing == 0) return LSQI_OK;
    return fail(err, LSQI_E_DOFS,
                "model '%s' lacks %d of the target's DOFs (point.component): %s%s; a transition "
                "needs every target DOF in the source",
                src->name, missing, list, missing > 10 ? ", ..." : "");
}

/*
 * Householder QR of M (m x n, by columns) in place: afterwards rows 0 .. min(m, n) - 1 of its
 * upper triangle are R of M = Q R (the rest is scratch).  Householder QR is backward stable
 * column by column, so ||R z|| is ||M z|| to rounding of the order of sum_j ||M_j|| |z_j| eps.
 */
static void householder_r(double *M, int m, int n) {
    for (int j = 0; j < n && j < m; ++j) {
        double *v = M + (size_t)j * m + j, norm = 0.0;
        int len = m - j;
        for (int i = 0; i < len; ++i) norm += v[i] * v[i];
        norm = sqrt(norm);
        if (norm == 0.0) continue;
        double alpha = v[0] > 0.0 ? -norm : norm; /* H x = alpha e_1, without cancellation */
        v[0] -= alpha;
        double half = -alpha * v[0]; /* v^T v / 2 */
        for (int k = j + 1; k < n; ++k) {
            double *y = M + (size_t)k * m + j, w = 0.0;
            for (int i = 0; i < len; ++i) w += v[i] * y[i];
            w /= half;
            for (int i = 0; i < len; ++i) y[i] -= w * v[i];
        }
        v[0] = alpha;
    }
}

lsqi_status lsqi_transition_new(const lsqi_table *table, const char *from, const char *to,
                                lsqi_method method, const double *energy_retention,
                                lsqi_transition **out, lsqi_error *err) {
    if (out == NULL) return fail(err, LSQI_E_ARGUMENT, "lsqi_transition_new: out is NULL");
    *out = NULL;
    if (table == NULL || from == NULL || to == NULL)
        return fail(err, LSQI_E_ARGUMENT,
                    "lsqi_transition_new: table, from and to must not be NULL");
    if (lsqi_method_name(method) == NULL)
        return fail(err, LSQI_E_ARGUMENT,
                    "method: expected one of lsqi, pinv, direct, zero; found %d", (int)method);
    int a = lsqi_table_find_model(table, from), b = lsqi_table_find_model(table, to);
    if (a < 0 || b < 0) {
        char names[240];
        size_t used = 0;
        for (int i = 0; i < table->n_models && used < sizeof names - 40; ++i)
            used += (size_t)snprintf(names + used, sizeof names - used, "%s'%s'", i ? ", " : "",
                                     table->models[i].name);
        if (used >= sizeof names - 40) snprintf(names + used, sizeof names - used, ", ...");
        return fail(err, LSQI_E_MODEL, "%s: no model '%.100s'; the table holds %s", table->path,
                    a < 0 ? from : to, names);
    }
    double rho[2];
    if (energy_retention == NULL) {
        lsqi_table_planned_retention(table, from, to, rho);
    } else {
        rho[0] = energy_retention[0];
        rho[1] = energy_retention[1];
    }
    if (!(rho[0] >= 0.0 && rho[0] <= 1.0 && rho[1] >= 0.0 && rho[1] <= 1.0))
        return fail(err, LSQI_E_ARGUMENT,
                    "energy_retention: expected fractions in [0, 1], found %.17g and %.17g",
                    rho[0], rho[1]);
    const model *src = &table->models[a], *dst = &table->models[b];
    int ks = src->info.n_modes, kd = dst->info.n_modes, m = dst->info.n_dofs;
    if (method == LSQI_METHOD_DIRECT && ks != kd)
        return fail(err, LSQI_E_MODES,
                    "method 'direct' copies generalized coordinates and needs the same number of "
                    "modes: '%s' has %d, '%s' %d",
                    src->name, ks, dst->name, kd);

    lsqi_transition *tr = calloc(1, sizeof *tr);
    int *rows = malloc((size_t)m * sizeof *rows);
    double *M = malloc((size_t)m * (size_t)(kd + ks) * sizeof *M); /* [A, S_rows], then QR */
    int nd = count_elastic(&dst->displacement, kd), nv = count_elastic(&dst->velocity, kd);
    int n = kd + ks, rq = m < n ? m : n;
    size_t doubles = (size_t)ks + (size_t)kd + 3 * (size_t)kd * (size_t)ks +
                     2 * (size_t)kd * (size_t)kd + (size_t)rq * (size_t)n +
                     secular_doubles(kd, nd) + secular_doubles(kd, nv);
    size_t bytes = doubles * sizeof(double) + (size_t)(nd + nv) * sizeof(int) + strlen(from) +
                   strlen(to) + 2;
    if (tr == NULL || rows == NULL || M == NULL || (tr->block = malloc(bytes)) == NULL) {
        free(rows);
        free(M);
        lsqi_transition_free(tr);
        return fail(err, LSQI_E_MEMORY, "lsqi_transition_new: out of memory");
    }
    lsqi_status st = match_dofs(src, dst, rows, err);
    if (st != LSQI_OK) {
        free(rows);
        free(M);
        lsqi_transition_free(tr);
        return st;
    }

    carver cv = {tr->block};
    double *om2 = carve(&cv, (size_t)ks), *om = carve(&cv, (size_t)kd);
    double *Wd = carve(&cv, (size_t)kd * ks), *Wv = carve(&cv, (size_t)kd * ks);
    double *P = carve(&cv, (size_t)kd * ks);
    double *Xd = carve(&cv, (size_t)kd * kd), *Xv = carve(&cv, (size_t)kd * kd);
    double *R = carve(&cv, (size_t)rq * n);
    double *sec = carve(&cv, secular_doubles(kd, nd) + secular_doubles(kd, nv));
    int *elastic = (int *)(void *)cv.next;
    char *names = (char *)(elastic + nd + nv);

    /* Every matrix of a transition is stored by columns (M[j * rows + i]), so that apply's
     * products run down contiguous columns, several rows at a time. */
    for (int j = 0; j < ks; ++j) om2[j] = src->omega[j] * src->omega[j];
    memcpy(om, dst->omega, (size_t)kd * sizeof *om);
    double *A = M, *S = M + (size_t)m * kd; /* by columns */
    for (int i = 0; i < m; ++i) {
        for (int j = 0; j < kd; ++j) A[(size_t)j * m + i] = dst->shapes[(size_t)i * kd + j];
        for (int j = 0; j < ks; ++j)
            S[(size_t)j * m + i] = src->src_shapes[(size_t)rows[i] * ks + j];
    }
    free(rows);
    for (int r = 0; r < kd; ++r)
        for (int c = 0; c < kd; ++c) {
            Xd[(size_t)c * kd + r] = dst->displacement.X[(size_t)r * kd + c];
            Xv[(size_t)c * kd + r] = dst->velocity.X[(size_t)r * kd + c];
        }
    /* W = U^T S_rows (kd x ks) for both sets. */
    const double *Us[2] = {dst->displacement.U, dst->velocity.U};
    double *Ws[2] = {Wd, Wv};
    for (int f = 0; f < 2; ++f)
        for (int j = 0; j < ks; ++j)
            for (int r = 0; r < kd; ++r) {
                double sum = 0.0;
                for (int i = 0; i < m; ++i) sum += Us[f][(size_t)i * kd + r] * S[(size_t)j * m + i];
                Ws[f][(size_t)j * kd + r] = sum;
            }
    /* pinv(A) = X C^-1 U^T for any GSVD of a full-column-rank A (A = U C X^-1), so the pinv
     * matrix is P = X_v diag(1/c_v) W_v, from the velocity set (the plain SVD of A), as
     * lsqi_prep/runtime.py forms it. */
    const double *cvel = dst->velocity.c;
    for (int j = 0; j < ks; ++j)
        for (int i = 0; i < kd; ++i) {
            double sum = 0.0;
            for (int r = 0; r < kd; ++r)
                sum += Xv[(size_t)r * kd + i] * (Wv[(size_t)j * kd + r] / cvel[r]);
            P[(size_t)j * kd + i] = sum;
        }
    /* The fit residuals through R: ||A x - S v|| = ||R [x; -v]||, ||S v|| = ||R[:, kd:] v||. */
    householder_r(M, m, n);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < rq; ++i) R[(size_t)j * rq + i] = i <= j ? M[(size_t)j * m + i] : 0.0;
    free(M);
    carver sc = {(char *)sec};
    secular_init(&tr->disp, &dst->displacement, kd, &sc, elastic);
    secular_init(&tr->vel, &dst->velocity, kd, &sc, elastic + nd);

    strcpy(names, from);
    strcpy(names + strlen(from) + 1, to);
    tr->ks = ks;
    tr->kd = kd;
    tr->m = m;
    tr->rho_v = rho[0];
    tr->rho_t = rho[1];
    tr->om2_src = om2;
    tr->om_dst = om;
    tr->Wd = Wd;
    tr->Wv = Wv;
    tr->Xd = Xd;
    tr->Xv = Xv;
    tr->P = P;
    tr->R = R;
    tr->rq = rq;
    tr->info = (lsqi_transition_info){names, names + strlen(from) + 1, method, rho[0], rho[1],
                                      ks, kd, m, kd + rq};
    *out = tr;
    return ok(err);
}

/* ------------------------------------------------------------------------------------------ */
/* Applying (guide sections 3 to 6): no allocation, no writes outside the caller's buffers     */

/*
 * SOLVE of guide section 4, as lsqi_prep/lsqi.py SecularProblem.solve: y (k) replaces beta
 * in place.  Returns LSQI_E_CONVERGENCE only if the bracket fails (not seen; corrupt input).
 */
static lsqi_status secular_solve(const secular *sp, double *y, double alpha, double *mu_out,
                                 int *it_out, lsqi_case *case_out, lsqi_error *err) {
    const double *beta = y; /* read before written, column by column */
    int k = sp->k, ne = sp->n_elastic;
    *it_out = 0;
    if (!(alpha > 0.0)) {
        for (int i = 0; i < k; ++i) y[i] = sp->rigid_y[i] * beta[i];
        *mu_out = ne ? HUGE_VAL : 0.0;
        *case_out = LSQI_CASE_RIGID_ONLY;
        return LSQI_OK;
    }
    /* phi(0), -phi'(0)/2 and ||p||^2, p = gamma o beta on the elastic columns. */
    double phi = 0.0, dphi = 0.0, pp = 0.0;
    for (int e = 0; e < ne; ++e) {
        double b = beta[sp->elastic[e]], g = sp->gamma[e];
        double q = b / g;
        phi += q * q;
        q = q / g;
        dphi += q * q;
        double p = g * b;
        pp += p * p;
    }
    double a2 = alpha * alpha;
    if (phi <= a2) {
        for (int i = 0; i < k; ++i) y[i] = beta[i] / sp->c[i];
        *mu_out = 0.0;
        *case_out = LSQI_CASE_INACTIVE;
        return LSQI_OK;
    }
    /* phi(mu) <= ||p||^2 / mu^2, so the root lies below hi. */
    double hi = sqrt(pp) / alpha, lo = 0.0, mu = 0.0;
    int it = 0;
    for (;;) {
        /* Newton on psi = 1/sqrt(phi) - 1/alpha: mu += phi (sqrt(phi)/alpha - 1) / (-phi'/2). */
        double next = mu + phi * (sqrt(phi) / alpha - 1.0) / dphi;
        if (!(lo < next && next < hi)) {
            double geo = sqrt(lo * hi), lin = lo + 0.01 * (hi - lo);
            next = lin > geo ? lin : geo; /* Python's max(geo, lin) */
        }
        if (fabs(next - mu) <= ULPS * DBL_EPSILON * next) {
            mu = next;
            break;
        }
        mu = next;
        phi = 0.0;
        dphi = 0.0;
        for (int e = 0; e < ne; ++e) {
            double p = sp->gamma[e] * beta[sp->elastic[e]];
            double d = sp->r[e] + mu;
            double q = p / d, qq = q * q;
            phi += qq;
            dphi += qq / d;
        }
        ++it;
        if (fabs(sqrt(phi) - alpha) <= RTOL * alpha) break;
        if (phi > a2)
            lo = mu;
        else
            hi = mu;
        if (hi - lo <= ULPS * DBL_EPSILON * hi) break;
        if (it >= LSQI_MAX_ITERATIONS)
            return fail(err, LSQI_E_CONVERGENCE,
                        "secular equation: no convergence in %d iterations (mu in [%.17g, %.17g], "
                        "alpha=%.17g)",
                        it, lo, hi, alpha);
    }
    for (int i = 0; i < k; ++i) y[i] = beta[i] / (sp->c[i] + mu * sp->t[i]);
    *mu_out = mu;
    *it_out = it;
    *case_out = LSQI_CASE_ACTIVE;
    return LSQI_OK;
}

/* out[0..7] = rows i..i+7 of M v, M by columns with leading dimension ld: eight independent
 * sums, in named variables so that they stay in registers (and the compiler may pair them in
 * vector registers); each sum still adds its terms in column order. */
static void block8(const double *M, int ld, int cols, const double *v, int i, double *out) {
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0, s4 = 0.0, s5 = 0.0, s6 = 0.0, s7 = 0.0;
    for (int j = 0; j < cols; ++j) {
        const double *c = M + (size_t)j * ld + i;
        double x = v[j];
        s0 += c[0] * x;
        s1 += c[1] * x;
        s2 += c[2] * x;
        s3 += c[3] * x;
        s4 += c[4] * x;
        s5 += c[5] * x;
        s6 += c[6] * x;
        s7 += c[7] * x;
    }
    out[0] = s0;
    out[1] = s1;
    out[2] = s2;
    out[3] = s3;
    out[4] = s4;
    out[5] = s5;
    out[6] = s6;
    out[7] = s7;
}

/* out (rows) = the first `rows` rows of M v, M by columns (leading dimension ld, cols). */
static void matvec(const double *M, int ld, int rows, int cols, const double *v, double *out) {
    int i = 0;
    for (; i + 8 <= rows; i += 8) block8(M, ld, cols, v, i, out + i);
    for (; i < rows; ++i) {
        double sum = 0.0;
        for (int j = 0; j < cols; ++j) sum += M[(size_t)j * ld + i] * v[j];
        out[i] = sum;
    }
}

static double ratio(double after, double before) {
    if (before == 0.0) return after == 0.0 ? 1.0 : HUGE_VAL;
    return after / before;
}

/* ||A x - b|| / ||b|| with b = S_rows v (||A x - b|| when b = 0), from R of [A, S_rows]:
 * u = R[:, kd:] v, w = R[:, :kd] x, ||b|| = ||u||, ||A x - b|| = ||w - u||.  `work` holds kd + rq
 * doubles. */
static double relative_residual(const lsqi_transition *tr, const double *x, const double *v,
                                double *work) {
    int rq = tr->rq, kd = tr->kd;
    double *u = work, *w = work + rq, nb = 0.0, nr = 0.0;
    matvec(tr->R + (size_t)kd * rq, rq, rq, tr->ks, v, u);
    matvec(tr->R, rq, kd, kd, x, w); /* rows kd.. of R[:, :kd] are 0 */
    for (int i = 0; i < rq; ++i) {
        double r = i < kd ? w[i] - u[i] : -u[i];
        nb += u[i] * u[i];
        nr += r * r;
    }
    nb = sqrt(nb);
    nr = sqrt(nr);
    return nb > 0.0 ? nr / nb : nr;
}

static lsqi_status check_state(const double *v, int n, const char *name, lsqi_error *err) {
    for (int j = 0; j < n; ++j)
        if (!isfinite(v[j]))
            return fail(err, LSQI_E_STATE, "state: expected finite values, found %g in %s[%d]",
                        v[j], name, j);
    return LSQI_OK;
}

lsqi_status lsqi_transition_apply(const lsqi_transition *tr, const double *eta,
                                  const double *eta_dot, double *eta_new, double *eta_dot_new,
                                  double *work, lsqi_diagnostics *diag, lsqi_error *err) {
    if (tr == NULL || eta == NULL || eta_dot == NULL || eta_new == NULL || eta_dot_new == NULL ||
        work == NULL)
        return fail(err, LSQI_E_ARGUMENT,
                    "lsqi_transition_apply: tr, eta, eta_dot, eta_new, eta_dot_new and work must "
                    "not be NULL");
    int ks = tr->ks, kd = tr->kd;
    lsqi_status st;
    if ((st = check_state(eta, ks, "eta", err)) != LSQI_OK ||
        (st = check_state(eta_dot, ks, "eta_dot", err)) != LSQI_OK)
        return st;
    double V0 = 0.0, T0 = 0.0;
    for (int j = 0; j < ks; ++j) {
        V0 += tr->om2_src[j] * (eta[j] * eta[j]);
        T0 += eta_dot[j] * eta_dot[j];
    }
    double mu_d = 0.0, mu_v = 0.0;
    int it_d = 0, it_v = 0;
    lsqi_case case_d = LSQI_CASE_NONE, case_v = LSQI_CASE_NONE;
    switch (tr->info.method) {
    case LSQI_METHOD_LSQI:
        matvec(tr->Wd, kd, kd, ks, eta, work);
        st = secular_solve(&tr->disp, work, sqrt(tr->rho_v * V0), &mu_d, &it_d, &case_d, err);
        if (st != LSQI_OK) return st;
        matvec(tr->Xd, kd, kd, kd, work, eta_new);
        matvec(tr->Wv, kd, kd, ks, eta_dot, work);
        st = secular_solve(&tr->vel, work, sqrt(tr->rho_t * T0), &mu_v, &it_v, &case_v, err);
        if (st != LSQI_OK) return st;
        matvec(tr->Xv, kd, kd, kd, work, eta_dot_new);
        break;
    case LSQI_METHOD_PINV:
        matvec(tr->P, kd, kd, ks, eta, eta_new);
        matvec(tr->P, kd, kd, ks, eta_dot, eta_dot_new);
        break;
    case LSQI_METHOD_DIRECT:
        memcpy(eta_new, eta, (size_t)kd * sizeof *eta_new);
        memcpy(eta_dot_new, eta_dot, (size_t)kd * sizeof *eta_dot_new);
        break;
    default:
        for (int i = 0; i < kd; ++i) eta_new[i] = eta_dot_new[i] = 0.0;
        break;
    }
    if (diag != NULL) {
        double V1 = 0.0, T1 = 0.0;
        for (int i = 0; i < kd; ++i) {
            double wx = tr->om_dst[i] * eta_new[i];
            V1 += wx * wx;
            T1 += eta_dot_new[i] * eta_dot_new[i];
        }
        *diag = (lsqi_diagnostics){
            .method = tr->info.method,
            .potential_before = V0,
            .potential_after = V1,
            .kinetic_before = T0,
            .kinetic_after = T1,
            .potential_ratio = ratio(V1, V0),
            .kinetic_ratio = ratio(T1, T0),
            .displacement_residual = relative_residual(tr, eta_new, eta, work),
            .velocity_residual = relative_residual(tr, eta_dot_new, eta_dot, work),
            .displacement_multiplier = mu_d,
            .velocity_multiplier = mu_v,
            .displacement_iterations = it_d,
            .velocity_iterations = it_v,
            .displacement_case = case_d,
            .velocity_case = case_v,
        };
    }
    return ok(err);
}
