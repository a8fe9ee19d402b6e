# Default thresholds of `lsqi-prep check` (lsqi_prep/check/config.py reads this file).
#
# A configuration given with `--config FILE` has the same layout and may set any subset of
# these keys; unknown or duplicate keys are errors naming the line.  Every value is a positive
# number unless stated.  "MATH.md" is the project's numerics note (section 5 holds the
# acceptance thresholds); the finding codes are listed in schemas/check-codes.md.
version: 1

modes:
  # Rigid-body mode: frequency < ratio x first elastic frequency.  MATH.md section 5.
  rigid_frequency_ratio: 1.0e-3
  # More rigid-body modes than this is reported (MS006): a free body has six.
  max_rigid_modes: 6
  # Mass-normalized output (NORM=MASS) must print |m_gen - 1| <= this.  MATH.md section 5
  # (printed data has about seven significant digits).
  mass_normalization: 1.0e-4
  # Eigenvalues against the file's own eigenvalue table and printed frequencies, relative.
  # Nastran prints seven significant digits, so two printings of one number agree to 1e-6;
  # 1e-5 leaves room for the radians and cycles columns being rounded independently.
  printed_rtol: 1.0e-5
  # Generalized stiffness against eigenvalue x generalized mass, relative (same reasoning:
  # a product of two seven-digit numbers).
  stiffness_rtol: 1.0e-5
  # Round-off level of eigenvalues, relative to the largest |eigenvalue| of the subcase:
  # decreases (rigid-body eigenvalues are noise and come in any order) and disagreements with
  # the eigenvalue table smaller than this are ignored.
  eigenvalue_noise: 1.0e-9

gridpoints:
  # cond(A), A = mass-normalized shapes at the selected DOFs.  MATH.md section 5:
  # warn above 1e3 (the fit cannot separate modes), fail above 1e8.
  cond_warn: 1.0e3
  cond_fail: 1.0e8

modelset:
  # Modes match from one model to the next when MAC >= this (MAC on the common DOFs).
  mac_match: 0.8
  # Modes whose frequencies differ by less than this (relative) are near-repeated and tracked
  # as one subspace (pitch/yaw pairs, rigid-body modes).
  repeated_rtol: 0.02
  # A near-repeated group matches when its largest principal angle to the matched modes'
  # span is below this, in degrees (cos^2 of 25 deg ~ 0.82, in line with mac_match).
  subspace_angle_deg: 25.0
  # The pinv fit's worst energy ratio (V1/V0 or T1/T0) above this is a twang (MX007).
  twang_ratio: 10.0
  # The LSQI fit's worst relative residual ||A x - b|| / ||b|| above this is reported (MX008).
  residual_warn: 0.3
  # Representative states besides each source mode alone: this many random states.
  random_states: 8
  # Seed of those random states (any integer >= 0), so that a report is reproducible.
  seed: 2012
  # Energy retention fraction rho of the LSQI constraint (MATH.md section 2), in (0, 1].
  energy_retention: 1.0
  # At an event (a separation: grids leave), a source mode with no match whose squared motion
  # lies at least this much on the leaving grids is counted as departing with them (MX010).
  event_leaving_share: 0.5
  # Without a topology change, more than this share of the principal angles between two
  # consecutive mode sets' spans above subspace_angle_deg is MX012 (at least two of them): a
  # model in other frames or units turns many directions; a mode crossing the edge of a count
  # window turns one, modes re-mixing within the shared span (burnout) none.
  unexplained_share: 0.3
  # Dispersed sets (the dispersion view): a dispersion's mode whose frequency lies more than
  # this many standard deviations (over the dispersions) from the mean is an outlier (MD003);
  # 3 sigma holds 99.7 % of a normal spread.  A mode's best MAC against the nominal below
  # mac_match is reported too (MD004).
  dispersion_outlier_sigma: 3.0

factors:
  # Identities of stored GSVD factors, MATH.md section 5, with tau = tau_factor*max(m,k)*eps:
  # ||U^T U - I||_F (and V) <= orthonormality_tau * tau,
  # max |c^2 + s^2 - 1| <= unit_circle_eps * eps,
  # ||U^T A X - diag(c)||_F / (||A|| ||X||) (same for B) <= residual_tau * tau,
  # cond(X) warn above cond_x_warn.  cond(A) uses the gridpoints section.
  tau_factor: 100.0
  orthonormality_tau: 1.0
  unit_circle_eps: 10.0
  residual_tau: 1.0
  cond_x_warn: 4.0e7

# Per-code severity overrides: {CODE: error | warning | info | off}, e.g. MX004-swapped: error.
severity: {}
