"""Which growth term (friction catenary or heading) dominates on each reference route: table and command."""

from __future__ import annotations

import argparse
import json
import sys

from auvsim.config import MapperConfig
from auvsim.errors import ConfigError
from auvsim.mapping.catenary import catenary_term_m, envelope_from_config, growth_params, heading_term_m


def dominance_table(
    cfg: MapperConfig | None = None, distances_m: tuple[float, ...] = (10.0, 25.0, 50.0)
) -> list[dict[str, object]]:
    """Catenary and heading terms on each reference route (its prior's 3-sigma half-width U saturates them)."""
    from auvsim.routes import REFERENCE_ROUTES

    cfg = cfg or MapperConfig()
    g = growth_params(cfg)
    a = g.catenary_parameter_m
    rows = []
    for path, spec in sorted(REFERENCE_ROUTES.items()):
        u = float(spec.initial_uncertainty_m)
        for d in distances_m:
            cat = float(catenary_term_m(d, a))
            head = float(heading_term_m(d, g.heading_error_deg))
            env = float(envelope_from_config(d, cfg, saturation_m=u))
            rows.append(
                {
                    "path": path,
                    "u_m": u,
                    "d_m": d,
                    "catenary_m": cat,
                    "heading_m": head,
                    "envelope_m": env,
                    "dominant": "catenary" if cat > head else "heading",
                    "saturated": bool(env >= u),
                }
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    """`python -m auvsim.mapping.growth_table [--set mapper.KEY=VALUE] [--json]`: the dominance table."""
    from auvsim.config import load_config

    ap = argparse.ArgumentParser(prog="python -m auvsim.mapping.growth_table", description=dominance_table.__doc__)
    ap.add_argument("--set", action="append", default=[], metavar="mapper.KEY=VALUE")
    ap.add_argument("--json", action="store_true", help="print the rows as JSON")
    args = ap.parse_args(argv)
    try:
        other = [s for s in args.set if not s.strip().startswith("mapper.")]
        if other:  # any other section would be accepted and change nothing in this table
            raise ConfigError(f"--set {other[0]!r}: this table reads mapper.KEY=VALUE settings only")
        cfg = load_config(None, args.set).mapper
        rows = dominance_table(cfg)
        g = growth_params(cfg)
    except ConfigError as exc:
        print(f"auvsim: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({"params": g.__dict__ | {"catenary_parameter_m": g.catenary_parameter_m}, "rows": rows}))
        return 0
    print(
        f"growth_model={g.model} cable_type={cfg.cable_type} w={g.submerged_weight_npm:.2f} N/m "
        f"mu={g.friction_coeff:g} H={g.bottom_tension_n:g} N a={g.catenary_parameter_m:.0f} m "
        f"psi={g.heading_error_deg:g} deg"
    )
    print(
        f"{'path':>4} {'U_m':>6} {'d_m':>5} {'catenary_m':>11} {'heading_m':>10} {'envelope_m':>11}  dominant  saturated"
    )
    for r in rows:
        print(
            f"{r['path']:>4} {r['u_m']:>6.1f} {r['d_m']:>5.0f} {r['catenary_m']:>11.3f} {r['heading_m']:>10.3f} "
            f"{r['envelope_m']:>11.3f}  {r['dominant']:<8}  {'yes (at U)' if r['saturated'] else 'no'}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
