"""Benchmark: the full cross-check (`chipload check`) against one plain build123d.import_step.

For each corpus STEP/IGES file, in the same process and run: the median of ``--repeat`` runs of
``build123d.import_step(path)`` (for IGES, OCCT's XDE IGES reader, which is what the
build123d side of the check uses) and of ``exchange.crosscheck.crosscheck(path)`` (two
independent imports + two exact measures + the comparison). Prints the ratio per file and
the median/max over the corpus. Goal: ratio <= 2.5.

    .venv/bin/python bench/exchange.py [--repeat 3] [--files PATTERN]
"""
from __future__ import annotations

import argparse
import fnmatch
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
CORPUS = ROOT.parent / "shared" / "corpus"


def _time(fn, repeat):
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--files", default="*", help="glob on file names (default: all)")
    ap.add_argument("--corpus", type=Path, default=CORPUS)
    args = ap.parse_args(argv)

    import build123d
    import cadquery  # noqa: F401 - load both libraries before timing anything

    from exchange.crosscheck import crosscheck
    from exchange.errors import ExchangeError
    from exchange.read import read_iges_shape

    files = sorted(p for p in args.corpus.iterdir()
                   if p.suffix.lower() in (".step", ".stp", ".iges", ".igs") and fnmatch.fnmatch(p.name, args.files))
    ratios = []
    print(f"{'file':55s} {'import s':>9s} {'check s':>9s} {'ratio':>6s}")
    for p in files:
        try:
            crosscheck(p)  # warm-up; also skips the files the check rejects
        except ExchangeError as e:
            print(f"{p.name[:55]:55s} {'-':>9s} {'-':>9s} {'-':>6s}  (rejected: {e})")
            continue
        if p.suffix.lower() in (".iges", ".igs"):
            t_imp = _time(lambda: read_iges_shape(str(p), xde=True), args.repeat)
        else:
            t_imp = _time(lambda: build123d.import_step(str(p)), args.repeat)
        t_chk = _time(lambda: crosscheck(p), args.repeat)
        ratios.append(t_chk / t_imp)
        print(f"{p.name[:55]:55s} {t_imp:9.3f} {t_chk:9.3f} {t_chk / t_imp:6.2f}")
    if ratios:
        print(f"\nratio check/import over {len(ratios)} files: median {statistics.median(ratios):.2f}, "
              f"max {max(ratios):.2f}; goal <= 2.5")
    return 0


if __name__ == "__main__":
    sys.exit(main())
