"""Mapper benchmark: 1 Hz ISAM2 update latency over path 3 with a realistic tracking stream, against batch re-solves."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from auvsim.config import DisplacementConfig, MapperConfig
from auvsim.mapping import CableMapper
from auvsim.mapping.synthetic import tracking_stream
from auvsim.routes import make_prior, reference_route


def main(seed: int = 0, batch_every: int = 100) -> None:
    route = reference_route(3, seed)
    prior = make_prior(route, DisplacementConfig(level="high"), seed)
    frames = tracking_stream(route, np.random.default_rng(seed), speed_mps=0.25, points_per_frame=4)
    tracemalloc.start()
    mapper = CableMapper(prior, MapperConfig())
    lat, isam, batch = [], [], []
    t_total = time.perf_counter()
    for k, f in enumerate(frames):
        if f.observation is not None:
            mapper.add_observation(f.observation, f.nav)
        t0 = time.perf_counter()
        mapper.update(f.nav)
        lat.append(time.perf_counter() - t0)
        isam.append(mapper.last_info.isam_s)
        if k % batch_every == batch_every - 1:
            t_total -= time.perf_counter()
            batch.append(mapper.batch_solve()[1])  # same graph re-solved from scratch (not counted)
            t_total += time.perf_counter()
    total = time.perf_counter() - t_total
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    lat_ms = 1e3 * np.array(lat)
    n_obs = sum(f.observation is not None for f in frames)
    print(
        f"path 3: {mapper.n_nodes} nodes, {len(frames)} updates at 1 Hz, {n_obs} observation frames, "
        f"{mapper.all_factors.size()} factors"
    )
    print(
        f"update latency median {np.median(lat_ms):.2f} ms, p95 {np.percentile(lat_ms, 95):.2f} ms, "
        f"max {lat_ms.max():.2f} ms (goal p95 <= 10 ms)"
    )
    print(f"  of which ISAM2 median {1e3 * np.median(isam):.2f} ms")
    print(f"total mapper time per mission {total:.2f} s; peak traced memory {peak / 2**20:.1f} MiB")
    b = 1e3 * np.array(batch)
    print(f"batch LM re-solve of the same graph: median {np.median(b):.1f} ms, last {b[-1]:.1f} ms")
    print(
        f"ratio batch / incremental (median): {np.median(b) / np.median(lat_ms):.1f}x; "
        f"last batch / p95 incremental: {b[-1] / np.percentile(lat_ms, 95):.1f}x"
    )


if __name__ == "__main__":
    main()
