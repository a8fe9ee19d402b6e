"""Seeded mutation testing of the readers: damaged files are refused, or read whole.

Each case takes one file of the corpus (the sample set and the real Nastran files), applies
one mutation chosen by a seeded generator (a line deleted, duplicated or swapped, a ``$`` or a
byte inserted, the file cut at a random offset or at a block boundary, a digit flipped, a
non-UTF-8 byte, a very long line), writes the result to a scratch folder and reads it.  The
outcome must be one of:

``refused``
    the reader raised an :class:`~lsqi_prep.errors.LsqiError` whose message names the file;
``same``
    it read the same subcases, modes and points (grids and frames for bulk data) as the
    original; values may differ where a digit was flipped;
``finding``
    it read something else, and ``check`` reports a finding the original does not have
    (for a punch file with the run's f06 as companion; for bulk data, with the mode set of
    the same run).

Anything else is a failure: ``crash`` (an exception outside the project's errors, or exit 3
through the command line), ``unclear`` (a refusal that does not name the file) or ``loss``
(a different reading and no finding).  ``python -m tests.fuzzing --cases N`` (``make fuzz``)
runs a longer campaign and prints every failure with its seed and mutation, so that it can be
replayed with ``--replay SEED``.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import functools
import re
import sys
import tempfile
import time
import types
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from lsqi_prep.errors import LsqiError
from lsqi_prep.readers import read_all
from lsqi_prep.readers.bdf import read_geometry

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "sample_fems"

FORMATS = ("f06", "punch", "csv", "bdf")
MUTATIONS = (
    "delete",
    "duplicate",
    "swap",
    "insert_dollar",
    "insert_byte",
    "truncate",
    "truncate_block",
    "flip_digit",
    "non_utf8",
    "long_line",
)


# --------------------------------------------------------------------------- the corpus
@dataclasses.dataclass(frozen=True)
class Target:
    """A file to mutate.

    ``pair`` is what ``check`` needs to see a partial reading: the companion eigenvalue source
    of a punch file, the mode-set file of the same run for bulk data.
    """

    fmt: str
    path: Path
    pair: Path | None = None

    @property
    def name(self) -> str:
        try:
            return self.path.relative_to(ROOT).as_posix()
        except ValueError:
            return self.path.as_posix().split("real_nastran/", 1)[-1]


#: Bulk data and the mode set of the same run, where its name does not say it
#: (``../shared/real_nastran/README.md``).  A deck without one is left out: nothing in a deck
#: shows that a GRID line is missing, only the mode set of the run can (``check``'s MS013).
DECK_RUNS = {
    "models/beam_modes/cbar_cbeam.blk": "models/beam_modes/beam_modes.f06",
    "vtpasquale+NASTRAN_CoFE/CoFE_examples/a5_fullScaleJoinedWing/fullJW.bdf": "vtpasquale+NASTRAN_CoFE/CoFE_examples/a5_fullScaleJoinedWing/modes.pch",
    "vtpasquale+NASTRAN_CoFE/CoFE_examples/a6_joinedwing/NASTRAN_comparisons/model_N.bdf": "vtpasquale+NASTRAN_CoFE/CoFE_examples/a6_joinedwing/NASTRAN_comparisons/modes.pch",
}


def corpus(real: Path | None, formats: Sequence[str] = FORMATS) -> list[Target]:
    """The sample files (two models) and the real files that read cleanly as they are (bulk
    data: those with a readable mode set of the same run)."""
    out = []
    for m in ("t000", "t125"):
        out += [
            Target("f06", SAMPLES / f"{m}.f06"),
            Target("punch", SAMPLES / f"{m}.pch", SAMPLES / f"{m}.f06"),
            Target("csv", SAMPLES / f"{m}.csv"),
            Target("bdf", SAMPLES / f"{m}.bdf", SAMPLES / f"{m}.csv"),
        ]
    if real is not None and real.is_dir():
        for p in sorted(real.rglob("*")):
            if "expected" in p.relative_to(real).parts or not p.is_file():
                continue
            ext = p.suffix.lower()
            if ext in (".f06", ".out"):
                out.append(Target("f06", p))
            elif ext == ".pch":
                out.append(Target("punch", p, _companion(p)))
            elif ext in (".bdf", ".dat", ".inp", ".blk"):
                rel = p.relative_to(real).as_posix()
                run = real / DECK_RUNS[rel] if rel in DECK_RUNS else _run_output(p)
                if run is not None:
                    out.append(Target("bdf", p, run))
    return [t for t in out if t.fmt in formats and _reads(t)]


def _companion(pch: Path) -> Path | None:
    """The f06 beside a punch file, when the pipeline pairs the two as they are."""
    from lsqi_prep.prepare import attach_companion
    from lsqi_prep.readers import read_eigenvalues

    f06 = pch.with_suffix(".f06")
    if not f06.is_file():
        return None
    try:
        tables = read_eigenvalues(f06)
        for ms in read_all(pch):
            attach_companion(ms, tables, _spec(pch, f06))
    except LsqiError:
        return None
    return f06


def _spec(source: Path, eigenvalues: Path):
    """What the companion step needs of a manifest's model spec."""
    return types.SimpleNamespace(source=source, eigenvalues=eigenvalues, name=source.stem)


def kinds(t: Target) -> Sequence[str]:
    """The mutations a target can be judged on.  A punch file cut at a block boundary is a
    complete-looking punch file: only the eigenvalue table of the same run can show the
    modes it lacks, so without one (or with one the pipeline does not pair with it yet) that
    cut is not tried."""
    if t.fmt == "punch" and t.pair is None:
        return tuple(k for k in MUTATIONS if k != "truncate_block")
    return MUTATIONS


def _run_output(deck: Path) -> Path | None:
    """The result file of the same run beside a deck, when one reads as a mode set."""
    stem = deck.stem.lower()
    for p in sorted(deck.parent.iterdir()) + sorted(deck.parent.parent.glob("demoout/*")):
        if p.suffix.lower() in (".f06", ".out", ".pch") and p.stem.lower() == stem:
            try:
                read_all(p)
            except LsqiError:
                continue
            return p
    return None


def _reads(t: Target) -> bool:
    """Only files that read as they are (and their pair): a mutation of a refused file proves
    nothing."""
    try:
        if t.fmt == "bdf":
            read_all(t.pair)
        _signature(t, t.path)
    except LsqiError:
        return False
    if t.fmt == "bdf" and re.search(rb"^\s*INCLUDE", t.path.read_bytes(), re.I | re.M):
        return False  # its includes are relative to a folder the mutated copy is not in
    return True


# --------------------------------------------------------------------------- mutations
_DIGITS = b"0123456789"


def _interesting(fmt: str, line: bytes) -> bool:
    """Lines where damage most often changes what a reader sees (headers, card names)."""
    s = line.lstrip()
    if fmt == "punch":
        return s.startswith(b"$")
    if fmt == "f06":
        return any(
            k in line
            for k in (b"E I G E N", b"EIGENVALUE", b"SUBCASE", b"POINT ID", b"CYCLES", b"MODE")
        ) or line.startswith(b"1")
    if fmt == "csv":
        return s.startswith(b"#") or b"mode" in line.lower()
    return s[:1].isalpha() or s[:1] in b",+*=$"


def _boundaries(fmt: str, lines: list[bytes]) -> list[int]:
    """Line numbers (0-based) where a block starts: cutting there ends the file cleanly."""
    out = []
    prev = None
    for i, ln in enumerate(lines):
        if fmt == "punch":
            hit = ln.startswith(b"$TITLE")
        elif fmt == "f06":
            hit = b"E I G E N V E C T O R" in ln or ln.startswith(b"1")
        elif fmt == "csv":
            key = ln.split(b",", 2)[:2] if not ln.startswith(b"#") else None
            hit = key is not None and prev is not None and key != prev
            prev = key if key is not None else prev
        else:
            hit = ln[:4].upper() in (b"GRID", b"CORD")
        if hit:
            out.append(i)
    return out


@dataclasses.dataclass(frozen=True)
class Source:
    """A file's bytes cut into lines, with the lines and block starts mutations aim at."""

    data: bytes
    lines: tuple[bytes, ...]
    marked: tuple[int, ...]
    blocks: tuple[int, ...]
    digits: np.ndarray  # byte offsets of the digits

    @classmethod
    def of(cls, data: bytes, fmt: str) -> Source:
        lines = data.splitlines(keepends=True)
        codes = np.frombuffer(data, np.uint8)
        return cls(
            data,
            tuple(lines),
            tuple(i for i, ln in enumerate(lines) if _interesting(fmt, ln)),
            tuple(_boundaries(fmt, lines)),
            np.flatnonzero((codes >= ord("0")) & (codes <= ord("9"))),
        )


def mutate(src: Source, rng: np.random.Generator, kind: str) -> tuple[bytes, str]:
    """One mutation of ``src``; returns the bytes and a description to replay it by."""
    data, lines, marked = src.data, list(src.lines), src.marked
    n = len(lines)

    def line() -> int:
        if marked and rng.random() < 0.5:
            return int(rng.choice(marked))
        return int(rng.integers(n))

    def col(i: int) -> int:
        text = lines[i].rstrip(b"\r\n")
        return 0 if rng.random() < 0.25 or not text else int(rng.integers(len(text) + 1))

    if kind == "delete":
        i = line()
        return b"".join(lines[:i] + lines[i + 1 :]), f"delete line {i + 1}"
    if kind == "duplicate":
        i = line()
        return b"".join(lines[: i + 1] + lines[i:]), f"duplicate line {i + 1}"
    if kind == "swap":
        i = line()
        j = min(i + 1, n - 1) if rng.random() < 0.5 else int(rng.integers(n))
        out = list(lines)
        out[i], out[j] = out[j], out[i]
        return b"".join(out), f"swap lines {i + 1} and {j + 1}"
    if kind in ("insert_dollar", "insert_byte", "non_utf8"):
        i = line()
        c = col(i)
        if kind == "insert_dollar":
            byte = b"$"
        elif kind == "non_utf8":
            byte = bytes([int(rng.integers(0x80, 0x100))])
        else:
            byte = bytes(
                [int(rng.integers(0x20, 0x7F) if rng.random() < 0.7 else rng.integers(256))]
            )
        out = list(lines)
        out[i] = lines[i][:c] + byte + lines[i][c:]
        return b"".join(out), f"insert {byte!r} in line {i + 1} at column {c + 1}"
    if kind == "truncate":
        k = int(rng.integers(len(data)))
        return data[:k], f"truncate at byte {k}"
    if kind == "truncate_block":
        starts = src.blocks[1:] or (n - 1,)
        i = int(rng.choice(starts))
        return b"".join(lines[:i]), f"truncate before line {i + 1} (a block boundary)"
    if kind == "flip_digit":
        if not src.digits.size:
            return data, "no digit to flip"
        k = int(rng.choice(src.digits))
        new = bytes([int(rng.choice([d for d in _DIGITS if d != data[k]]))])
        return data[:k] + new + data[k + 1 :], f"flip byte {k} {data[k : k + 1]!r} -> {new!r}"
    if kind == "long_line":
        i = line()
        c = col(i)
        fillers = (b" ", b"9", b"1.5 ", b",")
        filler = fillers[int(rng.integers(len(fillers)))]
        out = list(lines)
        out[i] = lines[i][:c] + filler * (200_000 // len(filler)) + lines[i][c:]
        return b"".join(out), f"insert 200000 bytes of {filler!r} in line {i + 1} at column {c + 1}"
    raise ValueError(f"kind: expected one of {MUTATIONS}, found {kind!r}")


# --------------------------------------------------------------------------- the oracle
def _signature(t: Target, path: Path):
    """What must not change silently: subcases, modes, DOFs; for bulk data, the grids of the
    run's mode set and the frames they are given in (grids and frames it does not use do
    not matter to it)."""
    if t.fmt == "bdf":
        g = read_geometry(path)
        used = np.intersect1d(g.point_ids, _pair_grids(t.pair))
        frames = np.unique(np.concatenate([g.cp[g.index(used)], g.cd[g.index(used)]]))
        return (tuple(used.tolist()), tuple(frames.tolist()))
    out = []
    for ms in read_all(path):  # the order of points within a mode is not what is compared
        order = np.lexsort(ms.dofs.T[::-1])
        types = dict(zip(ms.point_ids.tolist(), ms.point_types.tolist(), strict=True))
        out.append(
            (
                ms.subcase,
                tuple(ms.mode_ids.tolist()),
                ms.dofs[order].tobytes(),
                sorted(types.items()),
            )
        )
    return tuple(out)


@functools.lru_cache(maxsize=64)
def _pair_grids(path: Path) -> np.ndarray:
    return np.unique(np.concatenate([ms.point_ids[ms.point_types == "G"] for ms in read_all(path)]))


def _findings(t: Target, path: Path) -> collections.Counter:
    """How many errors and warnings of each code ``check`` reports on ``path`` (with the
    target's pair).  Codes are counted, not messages, whose figures change with the data."""
    from lsqi_prep.check.config import load_config
    from lsqi_prep.check.findings import Collector
    from lsqi_prep.check.inputs import with_companion
    from lsqi_prep.check.modes import check_geometry, check_sets, read_for_check
    from lsqi_prep.readers import read_eigenvalues

    cfg = load_config()
    out = Collector(cfg.severity)
    if t.fmt == "bdf":
        if t.pair is None:
            return collections.Counter()
        sets = read_all(t.pair)
        for ms in sets:
            check_geometry(ms, read_geometry(path), None, out, file=str(path))
    else:  # as check --manifest does, with the companion eigenvalue source of a punch file
        contents = read_for_check(path, out)
        if contents is not None:
            sets = contents.sets
            if t.pair is not None:
                tables = tuple(read_eigenvalues(t.pair))
                sets = tuple(with_companion(ms, tables, _spec(path, t.pair), out) for ms in sets)
            check_sets(str(path), sets, contents.tables, out, cfg)
    return collections.Counter(f.code for f in out.findings if f.severity in ("error", "warning"))


def _cli_exit(path: Path) -> int:
    from click.testing import CliRunner

    from lsqi_prep.cli import main

    return CliRunner().invoke(main, ["inspect", "--json", str(path)]).exit_code


@dataclasses.dataclass(frozen=True)
class Case:
    seed: int
    target: str
    mutation: str
    outcome: str
    detail: str = ""

    def line(self) -> str:
        return f"{self.outcome:8s} seed {self.seed} {self.target}: {self.mutation} -- {self.detail}"


FAILURES = ("crash", "unclear", "loss")


def run_case(
    t: Target,
    seed: int,
    scratch: Path,
    *,
    cli: bool = False,
    kinds: Sequence[str] = MUTATIONS,
    cache: dict | None = None,
) -> Case:
    """Mutate ``t`` with the generator seeded by ``seed`` and judge the reading.

    ``cache`` keeps, per target, its :class:`Source` and the original's reading.
    """
    cache = {} if cache is None else cache
    if t not in cache:
        cache[t] = (Source.of(t.path.read_bytes(), t.fmt), None)
    rng = np.random.default_rng(seed)
    kind = str(rng.choice(kinds))
    data, what = mutate(cache[t][0], rng, kind)
    path = scratch / f"s{seed}_{t.path.name}"
    path.write_bytes(data)
    try:
        outcome, detail = _judge(t, path, cache)
        if cli and outcome != "crash" and t.fmt != "bdf":
            code = _cli_exit(path)
            if code not in (0, 2):
                outcome, detail = "crash", f"lsqi-prep inspect exits {code}"
    finally:
        path.unlink()
    return Case(seed, t.name, what, outcome, detail)


def _judge(t: Target, path: Path, cache: dict) -> tuple[str, str]:
    source, original = cache[t]
    if original is None:
        original = (_signature(t, t.path), _findings(t, t.path))
        cache[t] = (source, original)
    try:
        sig = _signature(t, path)
    except LsqiError as e:
        if path.name not in str(e):
            return "unclear", f"{type(e).__name__}: {str(e)[:300]}"
        return "refused", str(e)[:300]
    except Exception as e:  # noqa: BLE001 - what the fuzzer is looking for
        return "crash", f"{type(e).__name__}: {str(e)[:300]}"
    if sig == original[0]:
        return "same", ""
    try:
        new = _findings(t, path) - original[1]
    except Exception as e:  # noqa: BLE001
        return "crash", f"check: {type(e).__name__}: {str(e)[:300]}"
    if new:
        return "finding", ", ".join(sorted(new))
    return "loss", _difference(original[0], sig, t.fmt)


def _difference(a, b, fmt: str) -> str:
    if fmt == "bdf":
        lost = sorted(set(a[0]) - set(b[0]))
        return f"grids {len(a[0])} -> {len(b[0])} (lost {lost[:8]}), frames {a[1]} -> {b[1]}"

    def modes(sig):
        return {(s[0], m) for s in sig for m in s[1]}

    lost, extra = sorted(modes(a) - modes(b)), sorted(modes(b) - modes(a))
    dofs = [len(s[2]) // 16 for s in a], [len(s[2]) // 16 for s in b]
    return (
        f"(subcase, mode) lost {lost[:8]}, new {extra[:8]}; DOFs per subcase {dofs[0]} -> {dofs[1]}"
    )


def campaign(
    targets: Sequence[Target],
    cases: int,
    *,
    seed: int = 0,
    cli_every: int = 0,
    kinds: Callable[[Target], Sequence[str]] = kinds,
    progress: Callable[[Case], None] | None = None,
) -> list[Case]:
    """``cases`` cases spread over ``targets`` in turn; case ``k`` uses seed ``seed + k``.

    ``cli_every``: also run ``lsqi-prep inspect`` on every n-th case (0: never); ``kinds``: the
    mutations to choose from for a target.
    """
    cache: dict = {}
    with tempfile.TemporaryDirectory() as d:
        out = []
        for k in range(cases):
            t = targets[k % len(targets)]
            cli = bool(cli_every) and k % cli_every == 0
            c = run_case(t, seed + k, Path(d), cli=cli, kinds=kinds(t), cache=cache)
            out.append(c)
            if progress is not None:
                progress(c)
    return out


def summary(results: Iterable[Case]) -> str:
    by = collections.defaultdict(collections.Counter)
    for c in results:
        by[c.target.rsplit(".", 1)[-1]][c.outcome] += 1
    order = ("refused", "same", "finding", *FAILURES)
    return "\n".join(
        f"{ext:5s} " + "  ".join(f"{o} {by[ext][o]}" for o in order) for ext in sorted(by)
    )


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.fuzzing", description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0, help="seed of the first case")
    ap.add_argument("--formats", default=",".join(FORMATS), help="comma-separated")
    ap.add_argument("--replay", type=int, default=None, help="run the one case of this seed")
    ap.add_argument("--cli-every", type=int, default=10, help="inspect through the CLI every n")
    args = ap.parse_args(argv)
    from tests.conftest import REAL_NASTRAN

    targets = corpus(REAL_NASTRAN, args.formats.split(","))
    if args.replay is not None:
        k = args.replay - args.seed
        res = campaign([targets[k % len(targets)]], 1, seed=args.replay, cli_every=1)
        print(res[0].line())
        return int(res[0].outcome in FAILURES)
    t0 = time.perf_counter()
    res = campaign(targets, args.cases, seed=args.seed, cli_every=args.cli_every)
    bad = [c for c in res if c.outcome in FAILURES]
    for c in bad:
        print(c.line())
    print(f"{len(res)} cases over {len(targets)} files in {time.perf_counter() - t0:.1f} s")
    print(summary(res))
    print(f"{len(bad)} failure(s)")
    return int(bool(bad))


if __name__ == "__main__":
    sys.exit(main())
