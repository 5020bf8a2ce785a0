"""`nonrigid.eigs(v, f, 300)` on a 10K-vertex mesh against robust_laplacian + scipy's eigsh, and
the binding's overhead over the CLI's solve (`nonrigid spectrum --json` reports its seconds).

    python crates/nonrigid-py/bench/bench_eigs.py [--cli target/release/nonrigid] [--repeat 3]

Build both sides with the same profile for the overhead figure (release: `maturin develop
--release` and `cargo build --release -p nonrigid-cli`). Prints one line per measurement and a
JSON summary; figures are the best of `--repeat` runs, all in this process and run.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
from conftest import torus  # noqa: E402

import nonrigid  # noqa: E402


def best_of(repeat, fn):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--cli", default=None, help="the nonrigid binary (default: target/release)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--k", type=int, default=300)
    args = ap.parse_args()
    repo = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
    cli = args.cli or os.path.join(repo, "target", "release", "nonrigid")

    v, f = torus(nu=200, nv=50, R=1.0, r=0.35, wobble=0.02, seed=1)  # 10,000 vertices
    k = args.k
    print(f"mesh: {len(v)} vertices, {len(f)} faces; k = {k}; load: {os.getloadavg()}")
    results = {"vertices": len(v), "k": k, "loadavg_start": os.getloadavg()}

    t_nr, (evals, _) = best_of(args.repeat, lambda: nonrigid.eigs(v, f, k))
    print(f"nonrigid.eigs: {t_nr:.3f} s")
    results["nonrigid_eigs_s"] = t_nr

    import scipy.sparse.linalg as sla

    def scipy_on(L, M):
        return sla.eigsh(L, k=k, M=M, sigma=-1e-8, which="LM")

    try:
        import robust_laplacian

        def rl():
            L, M = robust_laplacian.mesh_laplacian(v, f)
            return scipy_on(L, M)

        t_rl, (ev_rl, _) = best_of(args.repeat, rl)
        print(f"robust_laplacian + eigsh: {t_rl:.3f} s  (ratio {t_rl / t_nr:.2f}x)")
        results["robust_laplacian_eigsh_s"] = t_rl
        results["ratio_robust_laplacian_over_nonrigid"] = t_rl / t_nr
        results["max_rel_eval_diff_vs_robust_laplacian"] = float(
            np.max(np.abs(np.sort(ev_rl)[1:] - evals[1:]) / evals[1:])
        )
    except ImportError:
        print("robust_laplacian is not installed: skipped")

    L, M = nonrigid.laplacian(v, f)
    t_sp, (ev_sp, _) = best_of(args.repeat, lambda: scipy_on(L.tocsc(), M.tocsc()))
    print(f"scipy eigsh on nonrigid's (L, M): {t_sp:.3f} s  (ratio {t_sp / t_nr:.2f}x)")
    results["scipy_eigsh_same_LM_s"] = t_sp
    results["ratio_scipy_over_nonrigid"] = t_sp / t_nr
    results["max_rel_eval_diff_vs_scipy"] = float(
        np.max(np.abs(np.sort(ev_sp)[1:] - evals[1:]) / evals[1:])
    )

    if os.path.isfile(cli):
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "torus.off")
            nonrigid.Mesh(v, f).save(path)
            # The binding's solve through a file, like the CLI's.
            t_file, _ = best_of(args.repeat, lambda: nonrigid.eigs(nonrigid.load(path), k))
            cli_times = []
            for _ in range(args.repeat):
                out = subprocess.run([cli, "spectrum", path, "--k", str(k), "--json"],
                                     check=True, capture_output=True, text=True).stdout
                cli_times.append(json.loads(out)["seconds"])
            t_cli = min(cli_times)
        print(f"CLI solve (read + solve, its own timer): {t_cli:.3f} s; "
              f"binding load + eigs: {t_file:.3f} s; overhead {100 * (t_file / t_cli - 1):+.1f}%")
        results["cli_solve_s"] = t_cli
        results["binding_load_eigs_s"] = t_file
        results["binding_overhead_pct"] = 100 * (t_file / t_cli - 1)
    else:
        print(f"{cli} not found: CLI comparison skipped")
    results["loadavg_end"] = os.getloadavg()
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
