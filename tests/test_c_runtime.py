"""The reference C runtime (runtimes/c) against the Python runtime.

``make test`` builds the C runtime's programs (``make c-tests``: a plain build, an
AddressSanitizer + UBSan build and a ThreadSanitizer build, in ``build/c``) when a C compiler and
the HDF5 C library are present, and says so when they are not; these tests then use them.
Without the programs the tests are skipped with that reason, unless ``LSQI_REQUIRE_C`` is set
(as ``.ci/run`` sets it): then they fail.

The shared test vectors: for every ordered pair of models of the sample tables that a transition
can join (the target's DOFs all in the source), every method, the planned retention and two
overrides, and states that hit every solve case, the suite writes the states and the Python
runtime's answers (``lsqi-prep test vectors 1``, described in ``runtimes/c/tests/lsqi_check.c``),
and the C runtime must agree to 1e-12 relative.  The sample tables are the sample set's f06 table
(staging with retention 0.76), the same set with rigid-body modes kept (columns with s = 0), and
the strap-on booster set (per-segment gridpoints: across a separation the source reads the
target's rows from its transfer rows).
"""

from __future__ import annotations

import itertools
import os
import re
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest
import yaml

from lsqi_prep import runtime
from lsqi_prep.build import build_table
from lsqi_prep.errors import LsqiError
from lsqi_prep.manifest import load_manifest
from lsqi_prep.table.schema import load_schema

from .test_table import make_content, write_table

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_fems"
C_DIR = ROOT / "runtimes" / "c"
#: The sources of each program (to tell a stale build).
SOURCES = {
    "lsqi-check": [
        C_DIR / "lsqi_runtime.c",
        C_DIR / "lsqi_runtime.h",
        C_DIR / "tests/lsqi_check.c",
    ],
    "lsqi-transition": [
        C_DIR / "lsqi_runtime.c",
        C_DIR / "lsqi_runtime.h",
        C_DIR / "lsqi_transition.c",
    ],
}
#: Builds of the test driver and the example program (``make c-tests``).
BUILDS = {"plain": ROOT / "build/c", "asan": ROOT / "build/c/asan", "tsan": ROOT / "build/c/tsan"}
#: Lateral rigid-body modes (2, 3: translations; 5, 6: rotations about y and z) and 8 elastic
#: modes; the axial translation and the roll (modes 1 and 4) do not move the centreline's
#: lateral DOFs, so the fit could not see them.
RIGID_KEPT = {"ids": [2, 3, 5, 6, *range(7, 15)], "keep_rigid": True}
OVERRIDES = ((0.0, 0.0), (0.3, 0.6))
#: The diagnostics' numbers, in the vector file's order: V0, V1, T0, T1, V1/V0, T1/T0, the two
#: residuals, the two multipliers.
VALUES = runtime.Diagnostics._fields[1:11]


def _program(build: str, name: str) -> Path:
    path = BUILDS[build] / name
    if not path.exists():
        reason = (
            f"{path.relative_to(ROOT)} not built: `make test` builds it when a C compiler and the "
            "HDF5 C library are present (Debian: apt-get install gcc libhdf5-dev pkg-config)"
        )
        if os.environ.get("LSQI_REQUIRE_C"):
            pytest.fail(reason + "; LSQI_REQUIRE_C is set")
        pytest.skip(reason)
    newest = max(p.stat().st_mtime for p in SOURCES[name])
    if path.stat().st_mtime < newest:
        pytest.fail(f"{path.relative_to(ROOT)} is older than runtimes/c: run `make c-tests`")
    return path


def _run(build: str, name: str, *args, stdin: str | None = None):
    env = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1", "TSAN_OPTIONS": "halt_on_error=1"}
    return subprocess.run(
        [str(_program(build, name)), *map(str, args)],
        input=stdin,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
        check=False,
    )


# ---------------------------------------------------------------------------- sample tables


def _rigid_manifest(out: Path) -> Path:
    doc = yaml.safe_load((SAMPLES / "manifest-csv.yaml").read_text(encoding="utf-8"))
    for m in doc["models"]:
        for key in ("source", "geometry", "eigenvalues"):
            if key in m:
                m[key] = str(SAMPLES / m[key])
    doc["modes"] = RIGID_KEPT
    path = out / "rigid.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    out = tmp_path_factory.mktemp("c_runtime")
    paths = {"f06": out / "f06.h5", "rigid": out / "rigid.h5", "boosters": out / "boosters.h5"}
    build_table(load_manifest(SAMPLES / "manifest.yaml"), paths["f06"])
    build_table(load_manifest(_rigid_manifest(out)), paths["rigid"])
    build_table(load_manifest(SAMPLES / "boosters" / "manifest.yaml"), paths["boosters"])
    return paths


def _states(rng, src: runtime.Model, j: int):
    """States that between them hit every solve case: mixed, zero, one mode, equal energies."""
    k = src.n_modes
    mixed = (rng.standard_normal(k) * 1e-2, rng.standard_normal(k) * 1e-1)
    one = (np.eye(k)[j % k] * 1e-2, np.eye(k)[(j + 1) % k] * 1e-1)
    # Equal potential energy in every elastic mode; rigid-body coordinates (frequency below
    # 1e-3 of the highest, the kept modes of the rigid table) of the elastic ones' size.
    elastic = src.omega > 1e-3 * src.omega.max()
    size = np.where(elastic, src.omega[elastic].min() / np.where(elastic, src.omega, 1.0), 1.0)
    equal = (1e-2 * size * rng.choice([-1.0, 1.0], k), rng.standard_normal(k) * 1e-1)
    zero = (np.zeros(k), np.zeros(k))
    rates_only = (np.zeros(k), rng.standard_normal(k))
    return [mixed, one, equal, zero, rates_only]


def _feasible(table: runtime.Table, a: str, b: str) -> bool:
    have = {tuple(d) for d in runtime.source_dofs(table.model(a))[0].tolist()}
    return all(tuple(d) in have for d in table.model(b).dofs.tolist())


def _rounding_scales(tr: runtime.Transition, eta, eta_dot, res) -> list[float]:
    """The scale of each answer's rounding error: the computation with every term in absolute
    value (the componentwise error analysis of linear algebra, Higham ch. 3).

    Any implementation's answer is within gamma_n times this scale of the exact answer of its
    stored inputs (n the longest chain of sums, m + k_src + k_dst), whatever its summation
    order; so two runtimes may differ by twice that and no more.  Where nothing cancels the
    scale is the number itself and the bound is far below 1e-12 relative; where a number is
    a small difference of large terms (an energy held by coordinates far smaller than the rest
    of the state, the multiplier of a barely active constraint) it says how far double precision
    determines the number at all.  Order: eta_new, eta_dot_new (norm-wise), V0, V1, T0, T1,
    V1/V0, T1/T0, the two residuals, the two multipliers; 0 asks for exact equality.
    """
    d = res.diagnostics
    tgt = tr.target
    A, S = np.abs(tgt.shapes), np.abs(tr.S)
    fits = []
    for state, x, mu, fs in (
        (eta, res.eta, d.displacement_multiplier, tgt.displacement),
        (eta_dot, res.eta_dot, d.velocity_multiplier, tgt.velocity),
    ):
        if tr.method == "pinv":
            fs, mu = tgt.velocity, 0.0  # both fits use the velocity factors
        c, sv = fs["c"], fs["s"]
        g = np.abs(fs["U"]).T @ (S @ np.abs(state))  # the scale of beta = U^T S state
        s_mu = 0.0
        if tr.method == "direct":
            xs = np.abs(state)
        elif tr.method == "zero":
            xs = np.zeros_like(x)
        else:
            rigid_only = np.isinf(mu)
            den = c * c + (0.0 if rigid_only else mu) * sv * sv
            f = np.where(sv > 0, 0.0, 1.0 / c) if rigid_only else c / den
            dy = f * g  # the scale of y = f beta
            if tr.method == "lsqi" and 0.0 < mu < np.inf:
                # mu is found from phi(mu) = alpha^2: rounding in phi and alpha^2 moves it by
                # (d phi + d alpha^2) / |phi'|, and y_i by |y_i| s_i^2 / den_i per unit of mu.
                beta = fs["U"].T @ (tr.S @ state)
                e = sv > 0
                y = c * beta / den
                dphi = 2 * np.sum(sv[e] ** 4 * c[e] ** 2 * beta[e] ** 2 / den[e] ** 3)
                dmu = (2 * np.sum(sv[e] ** 2 * np.abs(y[e]) * dy[e]) + np.sum((sv * y) ** 2)) / dphi
                s_mu = float(mu + dmu)
                dy = dy + np.abs(y) * sv * sv / den * dmu
            xs = np.abs(fs["X"]) @ dy
        b = float(np.linalg.norm(tr.S @ state))
        s_res = float(np.linalg.norm(A @ xs) + np.linalg.norm(S @ np.abs(state)))
        fits.append((xs, s_res / b if b > 0 else s_res, s_mu))
    (xs, r_d, mu_d), (xds, r_v, mu_v) = fits
    s_v1 = d.potential_after + 2 * float(np.sum(tgt.omega**2 * np.abs(res.eta) * xs))
    s_t1 = d.kinetic_after + 2 * float(np.sum(np.abs(res.eta_dot) * xds))
    v0, t0 = d.potential_before, d.kinetic_before
    return [
        float(xs.max()),
        float(xds.max()),
        v0,
        s_v1,
        t0,
        s_t1,
        s_v1 / v0 if v0 > 0 else 0.0,
        s_t1 / t0 if t0 > 0 else 0.0,
        r_d,
        r_v,
        mu_d,
        mu_v,
    ]


def write_vectors(table: runtime.Table, path: Path, seed: int) -> list[dict]:
    """Write the test-vector file for every feasible pair of ``table``; returns the cases."""
    rng = np.random.default_rng(seed)
    cases = []
    lines = ["lsqi-prep test vectors 1", f"# {table.path}"]
    pairs = [(a, b) for a, b in itertools.permutations(table.models, 2) if _feasible(table, a, b)]
    for j, (a, b) in enumerate(pairs):
        src = table.model(a)
        states = _states(rng, src, j)
        runs = [("lsqi", None), ("pinv", None), ("zero", None)]
        runs += [("lsqi", rho) for rho in OVERRIDES]
        if src.n_modes == table.model(b).n_modes:
            runs.append(("direct", None))
        for method, rho in runs:
            tr = table.transition(a, b, method=method, energy_retention=rho)
            for eta, eta_dot in states:
                res = tr.apply(eta, eta_dot)
                d = res.diagnostics
                r = "- -" if rho is None else f"{rho[0]!r} {rho[1]!r}"
                numbers = [*eta, *eta_dot, *res.eta, *res.eta_dot, *(getattr(d, f) for f in VALUES)]
                scales = _rounding_scales(tr, eta, eta_dot, res)
                lines.append(
                    f"{a} {b} {method} {r} {len(eta)} {len(res.eta)} "
                    + " ".join(repr(float(x)) for x in numbers)
                    + f" {d.displacement_iterations} {d.velocity_iterations}"
                    + f" {d.displacement_case} {d.velocity_case} "
                    + " ".join(repr(x) for x in scales)
                )
                cases.append({"from": a, "to": b, "method": method, "rho": rho, **d.as_dict()})
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return cases


@pytest.fixture(scope="module")
def vectors(tables, tmp_path_factory):
    out = tmp_path_factory.mktemp("vectors")
    found = {}
    for i, (name, path) in enumerate(tables.items()):
        table = runtime.load(path)
        assert all(" " not in n for n in table.models)  # the file separates words by spaces
        vec = out / f"{name}.txt"
        found[name] = (path, vec, write_vectors(table, vec, seed=100 + i))
    return found


def test_the_vectors_cover_every_case(vectors):
    """The vectors are only worth what they cover: every solve case, both fits, both tables,
    the staging retention, rigid columns (s = 0), zero states, every method."""
    for name, (path, _, cases) in vectors.items():
        table = runtime.load(path)
        lsqi = [c for c in cases if c["method"] == "lsqi"]
        for fit in ("displacement", "velocity"):
            found = {c[f"{fit}_case"] for c in lsqi}
            assert found == {"rigid-only", "inactive", "active"}, (name, fit, found)
        assert {c["method"] for c in cases} == set(runtime.METHODS)
        assert any(c["potential_before"] == 0 and c["kinetic_before"] == 0 for c in cases)
        iterations = [c[f"{fit}_iterations"] for fit in ("displacement", "velocity") for c in lsqi]
        assert max(iterations) <= 15, name  # runtime-guide.md section 4 says so
        n = len(table.models)
        assert (
            len({(c["from"], c["to"]) for c in cases})
            == sum(_feasible(table, a, b) for a, b in itertools.permutations(table.models, 2))
            > n
        )
    staging = [c for c in vectors["f06"][2] if (c["from"], c["to"]) == ("t120", "t125")]
    assert any(c["rho"] is None and c["potential_ratio"] == pytest.approx(0.76) for c in staging)
    rigid = runtime.load(vectors["rigid"][0])
    assert any(np.any(rigid.model(n).displacement["s"] == 0) for n in rigid.models)
    assert all(np.all(rigid.model(n).velocity["s"] > 0) for n in rigid.models)
    # The separations of the strap-on set read rows the source holds only as transfer rows.
    boosters = runtime.load(vectors["boosters"][0])
    pairs = {(c["from"], c["to"]) for c in vectors["boosters"][2]}
    across = [
        (a, b)
        for a, b in pairs
        if not {tuple(d) for d in boosters.model(b).dofs.tolist()}
        <= {tuple(d) for d in boosters.model(a).dofs.tolist()}
    ]
    assert ("t100", "t102") in across and ("t200", "t202") in across


@pytest.mark.parametrize("build", ["plain", "asan"])
@pytest.mark.parametrize("name", ["f06", "rigid", "boosters"])
def test_c_agrees_with_python_on_the_shared_vectors(vectors, build, name):
    path, vec, cases = vectors[name]
    r = _run(build, "lsqi-check", "vectors", path, vec)
    assert r.returncode == 0, r.stdout + r.stderr
    summary = re.search(r"vectors: (\d+) cases, (\d+) transitions formed", r.stdout)
    assert summary and int(summary.group(1)) == len(cases), r.stdout
    assert "allocations during apply 0," in r.stdout, r.stdout
    assert "0 failure(s)" in r.stdout and not r.stderr, r.stdout + r.stderr


@pytest.mark.parametrize(("build", "rounds"), [("plain", 5), ("tsan", 1)])
def test_apply_from_several_threads_on_shared_transitions(vectors, build, rounds):
    """ThreadSanitizer reports any unsynchronized access, so one round suffices for it; the
    plain build looks for results that differ when threads run at the same time."""
    path, vec, cases = vectors["rigid"]
    r = _run(build, "lsqi-check", "threads", path, vec, 4, rounds)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"4 threads x {len(cases)} cases x {rounds} round(s)" in r.stdout
    assert "0 result(s) differ from one thread's, 0 error(s)" in r.stdout, r.stdout
    assert not r.stderr, r.stderr


# ---------------------------------------------------------------------------- the table index


def test_models_planned_transitions_and_switch_times(tables):
    r = _run("plain", "lsqi-check", "info", tables["f06"])
    assert r.returncode == 0, r.stdout
    table = runtime.load(tables["f06"])
    lines = r.stdout.splitlines()
    assert lines[0] == f"version {load_schema().version}"
    models = [line.split(" ", 5)[1:] for line in lines if line.startswith("model ")]
    assert [(n, float(t), int(k), int(m), label) for n, t, k, m, label in models] == [
        (
            n,
            table.model(n).time,
            table.model(n).n_modes,
            len(table.model(n).dofs),
            table.model(n).label,
        )
        for n in table.models
    ]
    planned = [line.split()[1:] for line in lines if line.startswith("planned ")]
    assert [(float(p[4]), p[0], p[1]) for p in planned] == table.switch_times()
    assert [(p[0], p[1], (float(p[2]), float(p[3]))) for p in planned] == table.transitions
    # lsqi_table_planned_retention gives each planned pair its own retention
    assert all(p[5] == "1" and (p[6], p[7]) == (p[2], p[3]) for p in planned)


def _tied_table(tmp_path) -> Path:
    """Three models, the last two at the same flight time."""
    content = make_content()
    content.models[1].time = 10.0
    content.models[2].time = 10.0
    return write_table(tmp_path / "tied.h5", content)


def test_model_at_flight_time_c_and_python(tables, tmp_path):
    for path in (tables["f06"], _tied_table(tmp_path)):
        table = runtime.load(path)
        times = [table.model(n).time for n in table.models]
        probes = sorted({*times, *(t - 1e-9 for t in times), *(t + 0.5 for t in times), -1e9, 1e9})
        r = _run("plain", "lsqi-check", "at", path, *map(repr, probes), "nan")
        assert r.returncode == 0, r.stdout
        assert r.stdout.split() == [table.model_at(t).name for t in probes] + ["-"]
    # The rule, spelled out: at a switch time the new model, before the first the first, after
    # the last the last; of models at the same time the last in table order.
    table = runtime.load(tables["f06"])
    assert table.model_at(75.0).name == "t075" and table.model_at(74.999).name == "t060"
    assert table.model_at(-5.0).name == "t000" and table.model_at(1e6).name == "t150"
    tied = runtime.load(tmp_path / "tied.h5")
    assert tied.model_at(10.0).name == tied.models[2]
    with pytest.raises(LsqiError, match="time: expected a flight time"):
        table.model_at(float("nan"))


# ---------------------------------------------------------------------------- refusals


def _copy(src: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "broken.h5"
    shutil.copyfile(src, dst)
    return dst


# Each edit changes an open copy of the f06 sample table; one that returns a number asks for the
# byte at that file offset to be flipped once the file is closed.


def _set_attr(name, value):
    def edit(f):
        if value is None:
            del f.attrs[name]
        else:
            f.attrs.create(name, np.bytes_(value))

    return edit


def _vlen_version(f):
    f.attrs.create("format_version", "1.0.0", dtype=h5py.string_dtype())


def _replace(where, data=None, **options):
    def edit(f):
        values = f[where][()] if data is None else data
        del f[where]
        f.create_dataset(where, data=values, **options)

    return edit


def _drop(where):
    def edit(f):
        del f[where]

    return edit


def _corrupt(where):
    def edit(f):
        info = f[where].id.get_chunk_info(0)
        return info.byte_offset + info.size // 2

    return edit


def _unsort_times(f):
    f["model_times"][3] = 1.0


#: case: (edit, C status, message fragment, whether the Python runtime refuses the file too)
REFUSALS = {
    "format-missing": (
        _set_attr("format", None),
        "LSQI_E_FORMAT",
        "not an lsqi-prep-table file: root attribute 'format' is missing",
        True,
    ),
    "format-wrong": (
        _set_attr("format", "other-table"),
        "LSQI_E_FORMAT",
        "not an lsqi-prep-table file (root attribute 'format' is 'other-table')",
        True,
    ),
    "version-major": (
        _set_attr("format_version", "2.0.0"),
        "LSQI_E_VERSION",
        "format version 2.0.0 is not supported; this reader supports 1.x.y",
        True,
    ),
    "version-two-parts": (
        _set_attr("format_version", "1.0"),
        "LSQI_E_VERSION",
        "format version '1.0' is not of the form MAJOR.MINOR.PATCH",
        True,
    ),
    "version-four-parts": (
        _set_attr("format_version", "1.0.0.1"),
        "LSQI_E_VERSION",
        "'1.0.0.1' is not of the form",
        True,
    ),
    "version-suffix": (
        _set_attr("format_version", "1.0.0rc1"),
        "LSQI_E_VERSION",
        "'1.0.0rc1' is not of the form",
        True,
    ),
    "version-prefix": (
        _set_attr("format_version", "v1.0.0"),
        "LSQI_E_VERSION",
        "'v1.0.0' is not of the form",
        True,
    ),
    "version-space": (
        _set_attr("format_version", "1.0.0 "),
        "LSQI_E_VERSION",
        "'1.0.0 ' is not of the form",
        True,
    ),
    "version-sign": (
        _set_attr("format_version", "+1.0.0"),
        "LSQI_E_VERSION",
        "'+1.0.0' is not of the form",
        True,
    ),
    "version-vlen": (
        _vlen_version,
        "LSQI_E_VERSION",
        "root attribute 'format_version': expected a scalar fixed-length ASCII string",
        True,
    ),
    "no-fletcher32": (
        _replace("models/t060/velocity/X"),
        "LSQI_E_CHECKSUM",
        "/models/t060/velocity/X: has no fletcher32 checksum filter",
        True,
    ),
    "gzip-no-fletcher32": (
        _replace("model_times", chunks=(11,), compression="gzip"),
        "LSQI_E_CHECKSUM",
        "/model_times: has no fletcher32 checksum filter",
        True,
    ),
    "corrupted": (
        _corrupt("models/t030/shapes"),
        "LSQI_E_CHECKSUM",
        "/models/t030/shapes: cannot be read: its fletcher32 checksum does not match",
        True,
    ),
    "missing": (
        _drop("models/t090/displacement/s"),
        "LSQI_E_LAYOUT",
        "/models/t090/displacement/s: required dataset is missing",
        True,
    ),
    "float32": (
        _replace("models/t000/shapes", dtype="<f4", fletcher32=True),
        "LSQI_E_LAYOUT",
        "/models/t000/shapes: expected float64 (little-endian)",
        True,
    ),
    "big-endian": (
        _replace("models/t000/omega", dtype=">f8", fletcher32=True),
        "LSQI_E_LAYOUT",
        "/models/t000/omega: expected float64 (little-endian)",
        True,
    ),
    "shape": (
        _replace("models/t015/shapes", np.ones((110, 9)), fletcher32=True),
        "LSQI_E_LAYOUT",
        "/models/t015/shapes: expected shape (110, 10), found (110, 9)",
        True,
    ),
    "unsorted-times": (
        _unsort_times,
        "LSQI_E_LAYOUT",
        "/model_times: expected non-decreasing times, found 1 after 30 (entry 3)",
        False,
    ),
}


@pytest.mark.parametrize("build", ["plain", "asan"])
@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_open_refuses_what_the_format_forbids(tables, tmp_path, build, case):
    edit, status, fragment, python_refuses = REFUSALS[case]
    path = _copy(tables["f06"], tmp_path)
    with h5py.File(path, "r+") as f:
        at = edit(f)
    if at is not None:
        with open(path, "r+b") as fh:
            fh.seek(at)
            byte = fh.read(1)
            fh.seek(at)
            fh.write(bytes([byte[0] ^ 0xFF]))
    r = _run(build, "lsqi-check", "info", path)
    assert r.returncode == 1 and r.stdout.startswith(f"{status}: {path}: "), r.stdout + r.stderr
    assert fragment in r.stdout, r.stdout
    assert not r.stderr, r.stderr  # HDF5 prints nothing of its own
    if python_refuses:
        with pytest.raises(LsqiError):
            runtime.load(path)


def test_open_accepts_a_later_minor_version_and_unknown_members(tables, tmp_path):
    path = _copy(tables["f06"], tmp_path)
    with h5py.File(path, "r+") as f:
        f.attrs.create("format_version", np.bytes_("1.7.3"))
        f.create_dataset("models/t000/future_member", data=np.ones(3))  # no checksum: not read
    r = _run("plain", "lsqi-check", "info", path)
    assert r.returncode == 0 and r.stdout.startswith("version 1.7.3\n"), r.stdout
    assert runtime.load(path).models == runtime.load(tables["f06"]).models


@pytest.mark.parametrize(
    ("args", "status", "fragment"),
    [
        (("t000", "t999", "lsqi"), "LSQI_E_MODEL", "no model 't999'; the table holds 't000', "),
        (("t125", "t120", "lsqi"), "LSQI_E_DOFS", "model 't125' lacks 48 of the target's DOFs"),
        (
            ("t000", "t015", "newton"),
            "LSQI_E_ARGUMENT",
            "method: expected one of lsqi, pinv, direct, zero; found 'newton'",
        ),
        (
            ("t000", "t015", "lsqi", "1.5", "1"),
            "LSQI_E_ARGUMENT",
            "expected fractions in [0, 1], found 1.5 and 1",
        ),
        (
            ("t000", "t015", "lsqi", "0.5", "-0.1"),
            "LSQI_E_ARGUMENT",
            "found 0.5 and -0.10000000000000001",
        ),
        (("t000", "t015", "lsqi", "nan", "1"), "LSQI_E_ARGUMENT", "found nan and 1"),
    ],
)
def test_form_refuses_with_a_status_and_a_message(tables, args, status, fragment):
    r = _run("plain", "lsqi-check", "form", tables["f06"], *args)
    assert r.returncode == 1 and r.stdout.startswith(status + ": "), r.stdout
    assert fragment in r.stdout, r.stdout
    table = runtime.load(tables["f06"])
    rho = (float(args[3]), float(args[4])) if len(args) == 5 else None
    with pytest.raises(LsqiError):
        table.transition(args[0], args[1], method=args[2], energy_retention=rho)


def test_form_retention_rules_and_direct(tables, tmp_path):
    # planned pair: the planned retention; unplanned pair: 1; an override in [0, 1] replaces it
    r = _run("plain", "lsqi-check", "form", tables["f06"], "t120", "t125", "lsqi")
    assert r.stdout.split()[4:6] == ["0.76000000000000001"] * 2
    r = _run("plain", "lsqi-check", "form", tables["f06"], "t000", "t125", "pinv")
    assert r.stdout.split()[1:9] == ["t000", "t125", "pinv", "1", "1", "10", "10", "62"]
    r = _run("plain", "lsqi-check", "form", tables["f06"], "t120", "t125", "lsqi", "0", "1")
    assert r.stdout.split()[4:6] == ["0", "1"]
    # direct copies coordinates and needs equal mode counts
    path = write_table(tmp_path / "t.h5", make_content())
    r = _run("plain", "lsqi-check", "form", path, "liftoff", "maxq", "direct")
    assert r.stdout.startswith("LSQI_E_MODES: method 'direct' copies generalized coordinates")
    assert "'liftoff' has 3, 'maxq' 4" in r.stdout


# ---------------------------------------------------------------------------- the example program


def test_example_program_matches_the_python_runtime(tables):
    table = runtime.load(tables["f06"])
    rng = np.random.default_rng(5)
    states = [rng.standard_normal(20) * 1e-2 for _ in range(3)] + [np.zeros(20)]
    for method in runtime.METHODS:
        text = "\n".join(" ".join(repr(float(x)) for x in s) for s in states) + "\n\n"
        r = _run("plain", "lsqi-transition", tables["f06"], "t120", "t125", method, stdin=text)
        assert r.returncode == 0 and not r.stderr, r.stderr
        rows = [np.array([float(x) for x in line.split()]) for line in r.stdout.splitlines()]
        assert len(rows) == len(states)
        tr = table.transition("t120", "t125", method=method)
        for s, got in zip(states, rows, strict=True):
            res = tr.apply(s[:10], s[10:])
            want = np.concatenate([res.eta, res.eta_dot])
            assert np.max(np.abs(got - want)) <= 1e-12 * max(np.max(np.abs(want)), 1e-300)


@pytest.mark.parametrize(
    ("args", "stdin", "fragment"),
    [
        ((), "", "usage: lsqi-transition TABLE FROM TO [METHOD]"),
        (("t060", "t075", "fast"), "", "method: expected one of lsqi, pinv, direct, zero"),
        (("t060", "t999"), "", "no model 't999'"),
        (
            ("t060", "t075"),
            "0 " * 20 + "\n" + "1 " * 19 + "\n",
            "stdin line 2: expected 20 numbers (eta then eta_dot, 10 modes of 't060'), found 19",
        ),
        (
            ("t060", "t075"),
            "1 " * 21 + "\n",
            "stdin line 1: expected 20 numbers (eta then eta_dot, 10 modes of 't060'), found more than 20",
        ),
        (("t060", "t075"), "\n" + "1 " * 19 + "x\n", "stdin line 2: word 20 is not a number"),
        (
            ("t060", "t075"),
            "nan " + "0 " * 19 + "\n",
            "stdin line 1: state: expected finite values, found nan in eta[0]",
        ),
    ],
)
def test_example_program_refuses_bad_input(tables, args, stdin, fragment):
    full = (tables["f06"], *args) if args else ()
    r = _run("asan", "lsqi-transition", *full, stdin=stdin)
    assert r.returncode == 2 and fragment in r.stderr, r.stderr
    assert r.stdout.count("\n") == (1 if "line 2" in fragment and "word" not in fragment else 0)


def test_example_program_refuses_a_missing_table(tmp_path):
    r = _run("plain", "lsqi-transition", tmp_path / "none.h5", "a", "b")
    assert r.returncode == 2
    assert f"{tmp_path / 'none.h5'}: cannot open: No such file or directory (LSQI_E_IO)" in r.stderr
    (tmp_path / "text.h5").write_text("not hdf5\n")
    r = _run("plain", "lsqi-transition", tmp_path / "text.h5", "a", "b")
    assert r.returncode == 2 and "not an HDF5 file" in r.stderr
