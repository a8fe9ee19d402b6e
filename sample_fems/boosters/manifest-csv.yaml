# lsqi-prep sample model set: a core stage with two strap-on boosters, booster separation
# and core separation.  Written by lsqi_prep.samples.strapon_files; do not edit by hand.
# Builds from the CSV files (mass-normalized, 9 significant digits).
# The boosters' grids are output in their own CORD2R frames: the bulk data rotates them.
format: lsqi-prep-manifest/1
models:
  - {name: t000, time: 0.0, source: t000.csv, geometry: t000.bdf, label: "liftoff"}
  - {name: t050, time: 50.0, source: t050.csv, geometry: t050.bdf, label: "boosters and core, t = 50 s"}
  - {name: t100, time: 100.0, source: t100.csv, geometry: t100.bdf, label: "booster burnout"}
  - {name: t102, time: 102.0, source: t102.csv, geometry: t102.bdf, label: "core after booster separation, t = 102 s"}
  - {name: t150, time: 150.0, source: t150.csv, geometry: t150.bdf, label: "core after booster separation, t = 150 s"}
  - {name: t200, time: 200.0, source: t200.csv, geometry: t200.bdf, label: "core burnout"}
  - {name: t202, time: 202.0, source: t202.csv, geometry: t202.bdf, label: "upper stage after core separation, t = 202 s"}
  - {name: t260, time: 260.0, source: t260.csv, geometry: t260.bdf, label: "upper stage after core separation, t = 260 s"}
# Elastic modes the lateral components observe (share >= 0.1), followed by MAC from
# model to model within each segment.
modes: {count: 12, observed: 0.1, track: true}
# Chosen per segment among the grids its models (and the source of the transition into
# it) have.
gridpoints: {method: auto}
components: [2, 3]
segments:
  - name: stack
    from: t000
  - name: core
    from: t102
    event: booster separation
    modes: {count: 10, observed: 0.1, track: true}
  - name: upper stage
    from: t202
    event: core separation
    modes: {count: 8, observed: 0.1, track: true, keep_rigid: true}
    gridpoints: {method: auto, count: 10}
# Sequential; at each separation only the share of the mass that stays keeps its energy.
transitions:
  sequential: true
  overrides:
    - {from: t100, to: t102, energy_retention: 0.84}
    - {from: t200, to: t202, energy_retention: 0.624}
