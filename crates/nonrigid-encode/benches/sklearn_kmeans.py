"""Baseline for issue 7: scikit-learn KMeans on the data written by the bench_encode example.

    cargo run --release -p nonrigid-encode --example bench_encode -- --npy /tmp/enc.npy
    python3 crates/nonrigid-encode/benches/sklearn_kmeans.py /tmp/enc.npy [K]

Same data, K = 1000, max_iter = 20, n_init = 1, init = k-means++, tol = 0 (run all iterations).
"""
import sys
import time

import numpy as np
from sklearn.cluster import KMeans

x = np.load(sys.argv[1]).reshape(-1, 64)
k = int(sys.argv[2]) if len(sys.argv) > 2 else 1000
t = time.perf_counter()
km = KMeans(n_clusters=k, init="k-means++", n_init=1, max_iter=20, tol=0.0,
            random_state=0, algorithm="lloyd").fit(x)
dt = time.perf_counter() - t
print(f"sklearn KMeans K={k} N={x.shape[0]} iters={km.n_iter_}: {dt:.2f} s, "
      f"inertia {km.inertia_:.6e}")
