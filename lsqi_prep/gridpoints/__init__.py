"""Gridpoint selection for the LSQI fit (MATH.md section 6).

The fit at a transition uses the new mode set's shapes at a few gridpoints.  Those rows must be
well conditioned for every model that takes part.  This package chooses them and explains the
choice; the tree follows the data:

- :mod:`.candidates`: which points may be chosen (pools, geometric filters, exclusions, forced
  points, restricted to the points the models have with the requested components);
- :mod:`.quality`: per-model blocks of mode shapes at the candidates and the conditioning of a
  selection (:class:`~.quality.FitQuality`); :mod:`.linalg` its dense kernels;
- the engines, trusting kernels that return points in the order chosen (every prefix is itself
  a selection): :mod:`.dopt` greedy forward D-optimal design (the default), :mod:`.efi`
  Kammer's Effective Independence, :mod:`.qr` QR column pivoting, and :mod:`.exchange` the
  condition-number exchange pass run after them;
- :mod:`.baselines`: random sets and evenly spaced points, for comparison;
- :mod:`.select`: :func:`~.select.select_points`, the checking front end over the engines;
- :mod:`.plan`: the manifest's gridpoints for a set of prepared models (explicit lists or
  ``method: auto``), with the figures the table's provenance and ``lsqi-prep pick`` report;
- :mod:`.plot`: a PNG of a selection.

Never form normal equations for the scores: condition numbers and log determinants come from
singular values of the selected rows.

This module imports nothing heavy: the manifest parser takes its vocabulary from here.
"""

#: Selection engines by name, as the manifest (``selection:``) and ``pick --method`` call them.
SELECTION_METHODS = ("dopt", "efi", "qr")
#: Default components: the two lateral translations.
DEFAULT_COMPONENTS = (2, 3)
