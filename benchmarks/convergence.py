"""Why large generated fleets converge slowly, and what pinning more agents does (docs/scale.md).

    .venv/bin/python benchmarks/convergence.py                       # the graph spectra only (seconds)
    .venv/bin/python benchmarks/convergence.py --run --usvs 20       # and each fleet flown in memory

For each graph and ``--pin-every`` setting, a fleet of one UAV and N USVs from
``fleet scenario generate`` (scenario.generate, no obstacles, Case 1's line):
the smallest real part of the eigenvalues of L + B, the graph Laplacian plus
the leader pinning, which bounds how fast the slowest mode of the consensus
error decays; with ``--run``, the fleet flown in memory for ``--duration`` s
(the scenario's own otherwise): its worst final formation error, its verdict
and how fast it ran.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fleet.options import RunOptions  # noqa: E402
from fleet.run import run_in_memory  # noqa: E402
from scenario.generate import FleetSpec, generate  # noqa: E402
from scenario.schema import Scenario  # noqa: E402


def pinned_laplacian_min_eig(s: Scenario) -> float:
    """min Re(eig(L + B)): L = D - A of the graph's a_ij, B = diag(a_i0)."""
    a = np.array(s.graph.adjacency, dtype=float)
    m = np.diag(a.sum(axis=1)) - a + np.diag(np.array(s.graph.leader_pinning, dtype=float))
    return float(np.linalg.eigvals(m).real.min())


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--usvs", type=int, nargs="+", default=[4, 10, 20, 50, 100], help="fleet sizes (USVs)")
    p.add_argument("--graphs", nargs="+", default=["chain", "ring", "knn"])
    p.add_argument("--pin-every", type=int, nargs="+", default=[0, 5], help="0: the first slot only")
    p.add_argument("--run", action="store_true", help="also fly each fleet in memory")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="sim time of each run")
    args = p.parse_args()
    header = f"{'USVs':>5} {'graph':>6} {'pin every':>9} {'pinned':>6} {'min eig(L+B)':>13}"
    if args.run:
        header += f" {'final max [m]':>13} {'verdict':>9} {'x real time':>11}"
    print(header)
    for n in args.usvs:
        for graph in args.graphs:
            for every in args.pin_every:
                s = generate(FleetSpec(uavs=1, usvs=n, graph=graph, pin_every=every)).scenario
                line = (f"{n:>5} {graph:>6} {every or '-':>9} {sum(w > 0 for w in s.graph.leader_pinning):>6} "
                        f"{pinned_laplacian_min_eig(s):>13.4f}")
                if args.run:
                    m = run_in_memory(s, RunOptions(), args.duration).metrics
                    line += (f" {m['formation_error_final_max_m']:>13.3f} {m['verdict']:>9} "
                             f"{m['realtime_factor']:>11.2f}")
                print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
