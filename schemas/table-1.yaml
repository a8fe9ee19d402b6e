# Layout of the lsqi-prep lookup table, format 1.
#
# This file is the one source of truth for the table: the package lsqi_prep/table/ writes, reads
# and validates from it, and lsqi_prep/table/schema.py renders schemas/table-1.md from it
# (together with schemas/runtime-guide.md).  Regenerate the documentation after any change:
#     .venv/bin/python -m lsqi_prep.table
#
# Member keys
#   name      HDF5 name of the attribute or dataset
#   dtype     '<f8' float64 LE, '<i8' int64 LE, '|u1' uint8, 'string' fixed-length ASCII
#   shape     list of dimension symbols (see `dimensions`) or integers; [] for a scalar attribute
#   units     physical units, '-' when dimensionless, '' for identifiers and text
#   required  true: a reader refuses a table without it; false: absent means "not known"
#   field     where the value lives in lsqi_prep.table.TableContent (dotted path, relative to the
#             TableModel for groups under /models/{model}; `a[].b` maps over a list; {factor_set}
#             is replaced by the factor set's name).  Defaults to `name`.
#   value     a constant the writer writes and the reader checks
#   derived   computed by the writer from other content (checked by the validator)
#   encoding  how a text field is stored: 'json' (JSON text in a string) or 'utf-8' (bytes, uint8)

format: lsqi-prep-table
version: "1.1.0"
title: lsqi-prep lookup table, format 1

description: |
  One HDF5 file holds everything a simulator needs to carry the elastic state of a launch
  vehicle across a change of finite-element model (J. Orr's energy-preserving LSQI transition):
  for each model, in flight-time order, the mode shapes at the selected gridpoint DOFs, the
  modal frequencies, and the generalized SVD factors of the displacement and velocity fitting
  problems; the transitions the build planned, with their energy retention; and the provenance
  of every number.

conventions:
  - >-
    **Byte order and types.** Every numeric dataset and attribute is little-endian: float64
    (`<f8`), int64 (`<i8`) or uint8 (`|u1`).
  - >-
    **Strings.** Fixed-length, null-padded ASCII only (`H5T_STRING`, `H5T_STR_NULLPAD`,
    `H5T_CSET_ASCII`), in datasets and in attributes alike; no variable-length strings anywhere.
    The length of a string array is the longest entry (at least 1); strip trailing NUL bytes.
  - >-
    **Array order.** Shapes are given in C (row-major) order, as h5py, the HDF5 C API and this
    document list them. Fortran and MATLAB see every array transposed: MATLAB `h5read` of
    `shapes`, listed here as `(m, k)`, returns a `k x m` array, so take `shapes.'` (and likewise
    `U.'`, `X.'`, `V.'`, `dofs.'`, `coordinates.'`). The "MATLAB size" column gives what
    `h5read` returns. Vectors of length n come back as `n x 1` columns.
  - >-
    **Storage and checksums.** Every dataset is chunked (a small dataset is a single chunk) and
    carries the filter pipeline shuffle, gzip (deflate), fletcher32 in that order, or only
    fletcher32. No other filter is used, so any HDF5 1.8 or later library reads the table
    without plugins, and a corrupted chunk is reported as a read error instead of returning
    wrong numbers.
  - >-
    **Fill values.** Since 1.1.0 every dataset's fill value is one that no data takes: the NaN
    with bits `0x7FF800004C535146` for float64, the smallest int64 (`-2^63`) for int64, and the
    byte `0xFF` for uint8 and strings (neither ASCII nor the start of a UTF-8 character). HDF5
    1.8 chunk indexes carry no checksum, and a damaged one can lose a chunk, which HDF5 then
    returns as fill values without an error; a reader refuses a dataset that holds its fill
    value anywhere.
  - >-
    **Scalars.** Scalars are attributes, never datasets (a scalar dataset cannot be chunked, so it
    could carry no checksum). Attributes live in the object headers, which the file format
    version used (HDF5 1.8 object header version 2, `libver=v108`) protects with its own
    metadata checksums.
  - >-
    **Order of models.** HDF5 lists group members in alphabetical order, not in the order they
    were written. The flight-time order of the models is therefore stored explicitly in
    `/model_names` (with `/model_times` and `/model_labels` in the same order); model `i` lives
    in the group `/models/<model_names[i]>`.
  - >-
    **Versions.** `format_version` is a semantic version. A reader accepts any table of the same
    major version and ignores members it does not know (a later minor version may add optional
    members); a different major version is refused.
  - >-
    **Missing values.** NaN in a float dataset means "not known" (coordinates of a model without
    geometry, generalized masses not printed by the source). An optional attribute that is
    absent means "not known" too.

dimensions:
  n_models: number of models (mode sets) in the table
  n_transitions: number of transitions the manifest plans
  n_manifest: length of the manifest text in bytes (UTF-8)
  m: number of selected DOFs of a model (rows of its fitting matrix A); m >= k
  k: number of modes a model retains (columns of A)
  p: number of distinct points among the selected DOFs of a model
  t: number of DOFs, beyond its own, at which transitions from a model read its shapes

placeholders:
  model:
    from: model_names
    meaning: one group per model, named as its entry of /model_names (ASCII, no '/', not '.', at most 255 characters)
  factor_set:
    values: [displacement, velocity]
    meaning: >-
      displacement: GSVD of (A, diag(omega)), the potential-energy constraint;
      velocity: GSVD of (A, I), the kinetic-energy constraint (the SVD of A)

# Members shared by the two factor sets (YAML anchors keep them in one place; not read as such).
definitions:
  factor_datasets: &factor_datasets
    - name: U
      dtype: <f8
      shape: [m, k]
      units: '-'
      required: true
      field: '{factor_set}.U'
      meaning: left factor of A, orthonormal columns; beta = U^T b
    - name: c
      dtype: <f8
      shape: [k]
      units: '-'
      required: true
      field: '{factor_set}.c'
      meaning: generalized singular values of A, U^T A X = diag(c)
    - name: s
      dtype: <f8
      shape: [k]
      units: '-'
      required: true
      field: '{factor_set}.s'
      meaning: generalized singular values of B, V^T B X = diag(s); c^2 + s^2 = 1; s = 0 for unconstrained (rigid-body) modes
    - name: X
      dtype: <f8
      shape: [k, k]
      units: '-'
      required: true
      field: '{factor_set}.X'
      meaning: nonsingular right factor; the transition's answer is x = X y
    - name: V
      dtype: <f8
      shape: [k, k]
      units: '-'
      required: true
      field: '{factor_set}.V'
      meaning: left factor of B = diag(w), orthonormal columns
    - name: w
      dtype: <f8
      shape: [k]
      units: rad/s (displacement), - (velocity)
      required: true
      field: '{factor_set}.w'
      meaning: the constraint weights, B = diag(w); omega for displacement, ones for velocity

  factor_checks: &factor_checks
    - name: orth_U
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.orth_U'
      meaning: '||U^T U - I||_F (threshold tau)'
    - name: orth_V
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.orth_V'
      meaning: '||V^T V - I||_F (threshold tau)'
    - name: cs
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.cs'
      meaning: 'max |c^2 + s^2 - 1| (threshold 10 eps)'
    - name: resid_A
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.resid_A'
      meaning: '||U^T A X - diag(c)||_F / (||A|| ||X||) (threshold tau)'
    - name: resid_B
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.resid_B'
      meaning: '||V^T B X - diag(s)||_F / (||B|| ||X||) (threshold tau)'
    - name: cond_A
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.cond_A'
      meaning: 2-norm condition number of A (warn > 1e3, fail > 1e8)
    - name: cond_X
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.cond_X'
      meaning: 2-norm condition number of X (warn > 4e7)
    - name: rank
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.rank'
      meaning: numerical rank of A, an integer stored as float64 (must equal k)
    - name: tau
      dtype: <f8
      shape: []
      units: '-'
      required: true
      field: 'checks.{factor_set}.tau'
      meaning: the tolerance the checks were held to, 100 max(m, k) eps

groups:
  - path: /
    description: The file's identity, the build's parameters and the models' flight-time order.
    attributes:
      - name: format
        dtype: string
        shape: []
        units: ''
        required: true
        value: lsqi-prep-table
        meaning: format name
      - name: format_version
        dtype: string
        shape: []
        units: ''
        required: true
        value: "1.1.0"
        meaning: semantic version of the format ("MAJOR.MINOR.PATCH")
      - name: tool_version
        dtype: string
        shape: []
        units: ''
        required: true
        field: tool_version
        meaning: version of lsqi-prep that wrote the table
      - name: created_utc
        dtype: string
        shape: []
        units: ''
        required: true
        field: created_utc
        meaning: creation time, UTC, ISO 8601 ("2024-05-01T12:00:00Z")
      - name: build_parameters
        dtype: string
        shape: []
        units: ''
        required: true
        field: build_parameters
        encoding: json
        meaning: every build parameter, as one JSON object
      - name: length_scale
        dtype: <f8
        shape: []
        units: model length unit per radian
        required: false
        field: length_scale
        meaning: >-
          the characteristic length that multiplies the rotational rows (components 4..6) of
          every model's shapes, transfer_shapes and factors (the manifest's length_scale, 1 when
          it gives none), so that rotations are fitted in length units; a runtime uses the
          stored rows as they are. Absent in format 1.0 tables (no scaling)
    datasets:
      - name: model_names
        dtype: string
        shape: [n_models]
        units: ''
        required: true
        field: 'models[].name'
        meaning: model names in flight-time order; model i is the group `/models/{model_names[i]}`
      - name: model_times
        dtype: <f8
        shape: [n_models]
        units: s
        required: true
        field: 'models[].time'
        meaning: flight time of each model, non-decreasing
      - name: model_labels
        dtype: string
        shape: [n_models]
        units: ''
        required: true
        field: 'models[].label'
        meaning: free-text label of each model (e.g. "max-q, 60 % propellant")

  - path: /provenance
    description: The manifest the table was built from.
    attributes:
      - name: manifest_sha256
        dtype: string
        shape: []
        units: ''
        required: true
        derived: manifest_sha256
        meaning: SHA-256 (hex) of the manifest_text bytes
    datasets:
      - name: manifest_text
        dtype: '|u1'
        shape: [n_manifest]
        units: ''
        required: true
        field: manifest_text
        encoding: utf-8
        meaning: the manifest file's text, UTF-8 bytes (MATLAB char(h5read(...)'))

  - path: /models
    description: A container with one group per model.

  - path: /models/{model}
    description: >-
      One model (mode set) at the selected gridpoint DOFs. Its own name and time (since 1.1.0)
      tie the group to its entry of /model_names: a group renamed or moved is refused.
    attributes:
      - name: name
        dtype: string
        shape: []
        units: ''
        required: false
        field: name
        meaning: the model's name, equal to the group's name and its entry of /model_names (written since 1.1.0)
      - name: time
        dtype: <f8
        shape: []
        units: s
        required: false
        field: time
        meaning: the model's flight time, equal to its entry of /model_times (written since 1.1.0)
    datasets:
      - name: dofs
        dtype: <i8
        shape: [m, 2]
        units: ''
        required: true
        meaning: >-
          selected DOFs, (point id, component); component 1..6 = T1 T2 T3 R1 R2 R3, 0 for scalar
          points; unique, and since 1.1.0 in ascending (point, component) order
      - name: point_ids
        dtype: <i8
        shape: [p]
        units: ''
        required: true
        meaning: the distinct points among dofs[:, 0]
      - name: coordinates
        dtype: <f8
        shape: [p, 3]
        units: model length unit
        required: true
        meaning: basic-frame coordinates of point_ids; NaN when the source has no geometry
      - name: shapes
        dtype: <f8
        shape: [m, k]
        units: model units (mass-normalized)
        required: true
        meaning: >-
          mass-normalized mode shapes at dofs, S^T M S = I, rotational rows multiplied by the
          root attribute length_scale; this is the fitting matrix A
      - name: mode_ids
        dtype: <i8
        shape: [k]
        units: ''
        required: true
        meaning: mode numbers as the source numbers them
      - name: eigenvalues
        dtype: <f8
        shape: [k]
        units: (rad/s)^2
        required: true
        meaning: eigenvalues as read (rigid-body modes may be slightly negative)
      - name: omega
        dtype: <f8
        shape: [k]
        units: rad/s
        required: true
        meaning: >-
          circular frequencies, sqrt(max(eigenvalue, 0)), and exactly 0 for the modes flagged in
          rigid whatever eigenvalue was printed; V = sum(omega^2 eta^2)
      - name: frequencies_hz
        dtype: <f8
        shape: [k]
        units: Hz
        required: true
        meaning: natural frequencies, omega / (2 pi)
      - name: generalized_mass
        dtype: <f8
        shape: [k]
        units: model mass unit
        required: true
        meaning: generalized masses as read, before normalization; NaN when not known
      - name: rigid
        dtype: '|u1'
        shape: [k]
        units: ''
        required: false
        meaning: >-
          1 for a mode the manifest's rigid-body rule (rigid_threshold) classified as rigid, 0
          otherwise. A rigid mode has omega = 0 exactly and s = 0 in the displacement factors:
          an unconstrained column of the LSQI fit, carrying no strain energy (MATH.md section
          1). Absent in format 1.0 tables (no mode flagged)
      - name: transfer_dofs
        dtype: <i8
        shape: [t, 2]
        units: ''
        required: false
        meaning: >-
          DOFs (point id, component) beyond dofs at which planned transitions from this model
          read its shapes: the fit DOFs of its targets that are not its own (another segment's
          gridpoints). Absent when there are none
      - name: transfer_shapes
        dtype: <f8
        shape: [t, k]
        units: model units (mass-normalized)
        required: false
        meaning: >-
          the mode shapes at transfer_dofs, scaled as shapes. A transition source -> target
          takes the source's rows at the target's dofs from dofs/shapes and
          transfer_dofs/transfer_shapes together

  - path: /models/{model}/{factor_set}
    description: >-
      GSVD factors of the model's fitting pair (A, diag(w)), with A = shapes, and the checks
      they passed (MATH.md section 5) as attributes.
    attributes: *factor_checks
    datasets: *factor_datasets

  - path: /models/{model}/provenance
    description: Where the model's numbers came from.
    attributes:
      - name: source_path
        dtype: string
        shape: []
        units: ''
        required: true
        field: provenance.source_path
        meaning: the source file as given in the manifest
      - name: source_sha256
        dtype: string
        shape: []
        units: ''
        required: true
        field: provenance.source_sha256
        meaning: SHA-256 (hex) of the source file's bytes
      - name: source_format
        dtype: string
        shape: []
        units: ''
        required: true
        field: provenance.source_format
        meaning: reader that read the source ("csv", "f06", "punch", ...)
      - name: subcase
        dtype: <i8
        shape: []
        units: ''
        required: false
        field: provenance.subcase
        meaning: Nastran subcase the modes came from; absent when the source has none
      - name: normalization
        dtype: string
        shape: []
        units: ''
        required: true
        field: provenance.normalization
        meaning: normalization of the vectors as read ("mass", "max" or "unknown")
      - name: geometry_path
        dtype: string
        shape: []
        units: ''
        required: false
        field: provenance.geometry_path
        meaning: the bulk-data file the coordinates came from; absent when none was given
      - name: build_info
        dtype: string
        shape: []
        units: ''
        required: false
        field: provenance.build_info
        encoding: json
        meaning: notes of the build on this model (rigid modes, selection, normalization), as JSON

  - path: /transitions
    description: >-
      The transitions the manifest plans, one entry per transition, in the manifest's order.
      Energy retention rho scales the energy the target may hold (1 keeps all of it).
    datasets:
      - name: from_model
        dtype: string
        shape: [n_transitions]
        units: ''
        required: true
        field: 'transitions[].from_'
        meaning: source model name (an entry of /model_names)
      - name: to_model
        dtype: string
        shape: [n_transitions]
        units: ''
        required: true
        field: 'transitions[].to'
        meaning: target model name (an entry of /model_names)
      - name: energy_retention_v
        dtype: <f8
        shape: [n_transitions]
        units: '-'
        required: true
        field: 'transitions[].energy_retention_v'
        meaning: rho_V, fraction of the potential (strain) energy retained
      - name: energy_retention_t
        dtype: <f8
        shape: [n_transitions]
        units: '-'
        required: true
        field: 'transitions[].energy_retention_t'
        meaning: rho_T, fraction of the kinetic energy retained
