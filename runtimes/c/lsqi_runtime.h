/*
 * lsqi_runtime.h - the reference C runtime for lsqi-prep lookup tables (format 1).
 *
 * Companion of schemas/runtime-guide.md: the guide says what to compute, this header says which
 * function computes it; each function names the guide's section it implements.  The runtime is
 * C99 and needs the HDF5 C library (1.8 or later) and nothing else (no LAPACK, no BLAS).
 *
 * Life cycle:
 *
 *     lsqi_error err;
 *     lsqi_table *table;
 *     if (lsqi_table_open("vehicle.h5", &table, &err) != LSQI_OK) { puts(err.message); ... }
 *     int now = lsqi_table_model_at(table, t);                    -- model active at time t
 *     lsqi_transition *tr;
 *     lsqi_transition_new(table, "t060", "t075", LSQI_METHOD_LSQI, NULL, &tr, &err);
 *     double *work = malloc(lsqi_transition_describe(tr)->workspace_size * sizeof(double));
 *     ...   in the simulation loop, once per switch:
 *     lsqi_transition_apply(tr, eta, eta_dot, eta_new, eta_dot_new, work, &diag, &err);
 *     ...
 *     lsqi_transition_free(tr);  lsqi_table_close(table);
 *
 * Threads and memory.  lsqi_table_open reads everything the runtime needs (every model's dofs,
 * shapes, omega and factors) into memory and closes the file, so only it touches HDF5 (the
 * HDF5 library is not thread-safe in its default build: open tables from one thread at a
 * time).  A table and a transition are never modified
 * after they are made: any number of threads may form transitions from one table and apply one
 * transition at the same time, each with its own state, outputs and workspace.
 * lsqi_transition_apply allocates nothing and has no static state: its scratch memory is the
 * caller's `work` array, whose size is fixed when the transition is formed.  A transition holds
 * copies of what it needs, so the table may be closed while transitions are in use.
 *
 * Errors.  Every function that can fail returns an lsqi_status and, when `err` is not NULL,
 * writes the status and a message into it ("<file>: <where>: expected ..., found ...").
 * lsqi_status_name gives the code's name.  Nothing is printed (HDF5's own error printing is
 * switched off while a table is read, and restored).
 *
 * Vectors.  The API takes and gives vectors only: states of k doubles in the model's mode order
 * (the order of the table's `omega`), eta and eta_dot as separate arrays.
 */
#ifndef LSQI_RUNTIME_H
#define LSQI_RUNTIME_H

#ifdef __cplusplus
extern "C" {
#endif

/* The table format this runtime reads: format name and the major version it accepts. */
#define LSQI_FORMAT_NAME "lsqi-prep-table"
#define LSQI_FORMAT_MAJOR 1
/* Iteration cap of the root-find (guide section 4); a correct bracket never reaches it. */
#define LSQI_MAX_ITERATIONS 100
/* Capacity of an error message, including the terminating NUL. */
#define LSQI_MESSAGE_SIZE 512

typedef enum {
    LSQI_OK = 0,
    LSQI_E_ARGUMENT,    /* a NULL pointer, an unknown method, a retention outside [0, 1] */
    LSQI_E_IO,          /* the file cannot be opened, or is not an HDF5 file */
    LSQI_E_FORMAT,      /* not an lsqi-prep table (root attribute `format`) */
    LSQI_E_VERSION,     /* `format_version` not MAJOR.MINOR.PATCH, or another major version */
    LSQI_E_LAYOUT,      /* a member missing, or of the wrong type or shape; inconsistent names */
    LSQI_E_CHECKSUM,    /* a dataset without the fletcher32 filter, or whose checksum fails */
    LSQI_E_MODEL,       /* no model of that name */
    LSQI_E_DOFS,        /* a target DOF that the source does not have */
    LSQI_E_MODES,       /* method "direct" between models with different numbers of modes */
    LSQI_E_STATE,       /* a state value that is not finite */
    LSQI_E_CONVERGENCE, /* the root-find did not converge in LSQI_MAX_ITERATIONS steps */
    LSQI_E_MEMORY       /* an allocation failed */
} lsqi_status;

/* A status and its message.  Pass NULL where the message is not wanted. */
typedef struct {
    lsqi_status status;
    char message[LSQI_MESSAGE_SIZE];
} lsqi_error;

/* "LSQI_OK", "LSQI_E_ARGUMENT", ...; "unknown status" for other values. */
const char *lsqi_status_name(lsqi_status status);

/* ------------------------------------------------------------------------------------------ */
/* Tables (guide sections 0 and 1)                                                           */

typedef struct lsqi_table lsqi_table;

/* One model, in the table's flight-time order. */
typedef struct {
    const char *name;  /* entry of /model_names: the group /models/<name> */
    const char *label; /* free text */
    double time;       /* flight time, s; non-decreasing over the table */
    int n_modes;       /* k: modes retained (columns of the shapes) */
    int n_dofs;        /* m: selected gridpoint DOFs (rows of the shapes) */
} lsqi_model;

/* One planned transition (an entry of /transitions). */
typedef struct {
    const char *from, *to;     /* model names */
    int from_index, to_index;  /* their indices in the table */
    double energy_retention_v; /* rho_V, fraction of potential energy kept */
    double energy_retention_t; /* rho_T, fraction of kinetic energy kept */
    double switch_time;        /* the target's flight time: when lsqi_table_model_at changes */
} lsqi_planned;

/*
 * Open a table and read what the runtime needs (guide section 0): checks the root attribute
 * `format` (LSQI_FORMAT_NAME) and `format_version` (three dot-separated decimal integers,
 * major LSQI_FORMAT_MAJOR), reads the model index, the planned transitions and, for every
 * model, dofs, shapes, omega and the factors U, c, s, X of both factor sets, and the optional
 * transfer_dofs / transfer_shapes (format 1.1: the rows a transition from the model reads
 * beyond its own fit rows; a transition's source rows are looked up in dofs, then in
 * transfer_dofs).  Every dataset it
 * reads must carry the fletcher32 filter (LSQI_E_CHECKSUM names the one that does not) and is
 * read with checksum verification; types and shapes are checked against the format.  Members
 * the runtime does not read are ignored, as the version rule asks.
 * On success *out is a table to release with lsqi_table_close; on failure *out is NULL.
 */
lsqi_status lsqi_table_open(const char *path, lsqi_table **out, lsqi_error *err);
void lsqi_table_close(lsqi_table *table); /* NULL is allowed */

const char *lsqi_table_path(const lsqi_table *table);
const char *lsqi_table_format_version(const lsqi_table *table); /* e.g. "1.0.0" */
int lsqi_table_model_count(const lsqi_table *table);
/* Model `index` (0 .. count-1) in flight-time order; NULL when out of range. */
const lsqi_model *lsqi_table_model(const lsqi_table *table, int index);
/* Index of the model named `name`, or -1. */
int lsqi_table_find_model(const lsqi_table *table, const char *name);
int lsqi_table_planned_count(const lsqi_table *table);
/* Planned transition `index`, in the table's order; NULL when out of range. */
const lsqi_planned *lsqi_table_planned(const lsqi_table *table, int index);
/*
 * The retention the table plans for from -> to (the first planned entry of that pair) in
 * rho[0] (rho_V) and rho[1] (rho_T); returns 1.  A pair that is not planned gets 1 and 1 and
 * the call returns 0 (guide section 1).  Returns -1 when a name is not a model.
 */
int lsqi_table_planned_retention(const lsqi_table *table, const char *from, const char *to,
                                 double rho[2]);
/*
 * The model active at flight time `time` (s), as an index (guide section 1, "The model of a
 * flight time"): the last model, in table order, whose time is <= `time`, so each model holds
 * from its own time until the next model's, and at exactly a switch time the new model is
 * active.  Before the first model's time it is model 0, after the last model's time the last
 * model.  Returns -1 for a NaN time.
 */
int lsqi_table_model_at(const lsqi_table *table, double time);

/* ------------------------------------------------------------------------------------------ */
/* Transitions (guide sections 2 to 6)                                                        */

typedef enum {
    LSQI_METHOD_LSQI = 0, /* energy-constrained fits (sections 3 and 4) */
    LSQI_METHOD_PINV,     /* unconstrained least squares (section 5) */
    LSQI_METHOD_DIRECT,   /* copy the generalized coordinates (same number of modes) */
    LSQI_METHOD_ZERO      /* reset to zero */
} lsqi_method;

/* "lsqi", "pinv", "direct", "zero"; NULL for other values. */
const char *lsqi_method_name(lsqi_method method);
/* The method named `name` in *out; LSQI_E_ARGUMENT (with the accepted names) otherwise. */
lsqi_status lsqi_method_parse(const char *name, lsqi_method *out, lsqi_error *err);

/* How a fit was solved (guide section 4). */
typedef enum {
    LSQI_CASE_RIGID_ONLY = 0, /* alpha <= 0: elastic coordinates 0, unconstrained ones fitted */
    LSQI_CASE_INACTIVE = 1,   /* the least-squares fit is within the energy: mu = 0 */
    LSQI_CASE_ACTIVE = 2,     /* the constraint binds: mu > 0 from the root-find */
    LSQI_CASE_NONE = 3        /* the method solves no constrained fit (pinv, direct, zero) */
} lsqi_case;

/* "rigid-only", "inactive", "active", "none"; NULL for other values.  (The Python runtime
 * reports the method's name where this runtime says LSQI_CASE_NONE.) */
const char *lsqi_case_name(lsqi_case c);

/* What an apply did (guide section 6), as the Python runtime's Diagnostics. */
typedef struct {
    lsqi_method method;
    double potential_before, potential_after; /* V0, V1 = sum (omega x)^2 */
    double kinetic_before, kinetic_after;     /* T0, T1 = sum x_dot^2 */
    double potential_ratio, kinetic_ratio;    /* V1/V0, T1/T0; 1 if both 0, inf if only V0 is */
    double displacement_residual;             /* ||A x - b|| / ||b|| (||A x - b|| when b = 0) */
    double velocity_residual;                 /* the same for the rates */
    double displacement_multiplier;           /* mu of the fit: 0 inactive, inf rigid-only */
    double velocity_multiplier;
    int displacement_iterations; /* root-find iterations (0 unless active) */
    int velocity_iterations;
    lsqi_case displacement_case, velocity_case;
} lsqi_diagnostics;

typedef struct lsqi_transition lsqi_transition;

typedef struct {
    const char *from, *to; /* model names (the transition's own copies) */
    lsqi_method method;
    double energy_retention_v, energy_retention_t; /* rho_V, rho_T in use */
    int source_modes;      /* k_src: length of eta, eta_dot */
    int target_modes;      /* k_dst: length of eta_new, eta_dot_new */
    int n_dofs;            /* m: the target's DOFs, where the fits are made */
    int workspace_size;    /* doubles of `work` apply needs: k_dst + min(m, k_dst + k_src) */
} lsqi_transition_info;

/*
 * Form the transition from -> to (guide section 2): match the target's DOFs in the source, form
 * W = U^T S_rows for both factor sets, the pinv matrix, the root-find's constants, and for the
 * fit residuals the R of a QR factorization of [A, S_rows].
 * `energy_retention` is NULL for the planned retention (1 and 1 when the pair is not planned),
 * or two fractions {rho_V, rho_T} in [0, 1] that override it.
 * On success *out is a transition to release with lsqi_transition_free; on failure NULL.
 */
lsqi_status lsqi_transition_new(const lsqi_table *table, const char *from, const char *to,
                                lsqi_method method, const double *energy_retention,
                                lsqi_transition **out, lsqi_error *err);
void lsqi_transition_free(lsqi_transition *tr); /* NULL is allowed */
const lsqi_transition_info *lsqi_transition_describe(const lsqi_transition *tr);

/*
 * Carry a state across the switch (guide sections 3 to 6).
 *
 *   eta, eta_dot          (k_src) generalized coordinates and rates in the source basis
 *   eta_new, eta_dot_new  (k_dst) the new state in the target basis; must not overlap inputs
 *   work                  workspace_size doubles of scratch (contents on entry do not matter)
 *   diag                  the diagnostics, or NULL: then none are computed (which saves the
 *                         residuals' products) and the new state is the same
 *
 * Allocates nothing; safe to call from several threads at once, on one transition or several,
 * as long as each call has its own outputs, work and diag.  A state value that is not finite is
 * refused (LSQI_E_STATE) before anything is written, as the Python runtime refuses it.  On
 * any failure the outputs are not a state: do not use them.
 */
lsqi_status lsqi_transition_apply(const lsqi_transition *tr, const double *eta,
                                  const double *eta_dot, double *eta_new, double *eta_dot_new,
                                  double *work, lsqi_diagnostics *diag, lsqi_error *err);

#ifdef __cplusplus
}
#endif

#endif /* LSQI_RUNTIME_H */
