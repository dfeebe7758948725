"""Experiment machinery overhead: 75 Table III runs of a trivial mission, in-process vs the local pool."""

import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

from auvsim.config import Config
from auvsim.experiments import run_sweep, table3_grid

FAKE = "test_experiments_fakes:fake_mission"


def main() -> None:
    specs = table3_grid(Config(), trials=5)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        run_sweep(specs, Path(d) / "serial", run_fn=FAKE, workers=0, progress=False)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        run_sweep(specs, Path(d) / "pool", run_fn=FAKE, workers=2, progress=False)
        pool = time.perf_counter() - t0
        t0 = time.perf_counter()
        s = run_sweep(specs, Path(d) / "pool", run_fn=FAKE, workers=2, progress=False)
        resume = time.perf_counter() - t0
    print(f"in-process: 75 runs {serial:.2f} s ({1000 * serial / 75:.1f} ms per run, baseline)")
    print(
        f"local pool (2 workers, incl. start): {pool:.2f} s ({1000 * pool / 75:.1f} ms per run), ratio {pool / serial:.2f}"
    )
    print(f"resume with all {s.skipped} done: {resume:.2f} s, ratio {resume / serial:.2f}")


if __name__ == "__main__":
    import argparse

    argparse.ArgumentParser(description=__doc__).parse_args()
    main()
