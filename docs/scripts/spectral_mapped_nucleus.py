"""Numbers and figure of docs/spectral.md, "Surface-fitted nucleus".

Homogeneous ellipsoid 1 : 0.8 : 0.6 (lag 0.2, M/R = 1e-14) on the spectral solver with
the spherical nucleus and with the nucleus fitted to the ellipsoid (nucleus_shape), on
the resolution ladder and at 17 x 13 x n_phi; the mapped Poisson problem (off-centre
Plummer); GMRES iteration counts and wall times.  Run from the repository root:

    python docs/scripts/spectral_mapped_nucleus.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import test_spectral_mapped_nucleus as t  # noqa: E402
from cfframe_spectral import mapped  # noqa: E402
from cfframe_spectral.discretization import SpectralDiscretization  # noqa: E402

LADDER = [(9, 7, 6), (13, 9, 8), (17, 13, 12), (21, 15, 14), (25, 17, 16)]
PHI = [8, 12, 16, 20, 24, 28]


class Counter:
    """Counts GMRES iterations of every mapped solve (wraps MappedNucleus.solve)."""

    def __init__(self):
        self.calls, self.its = 0, []
        self._orig = mapped.MappedNucleus.solve
        counter = self

        def solve(self_, disc, src, par):
            out = counter._orig(self_, disc, src, par)
            counter.calls += 1
            counter.its.extend(self_.last_iterations)
            return out

        mapped.MappedNucleus.solve = solve

    def reset(self):
        self.calls, self.its = 0, []


def timed(resolutions, shape):
    out = []
    for res in resolutions:
        t0 = time.perf_counter()
        err, mass = t.ellipsoid_errors([res], shape)
        out.append((float(err[0]), float(mass[0]), time.perf_counter() - t0))
    return out


def main():
    counter = Counter()
    data = {}
    t.ellipsoid_errors([(9, 7, 6)])  # compile / warm caches
    data["ladder_sphere"] = timed(LADDER, "sphere")
    counter.reset()
    rows = []
    for res in LADDER:
        counter.reset()
        (e, m, w), = timed([res], "ellipsoid")
        rows.append((e, m, w, counter.calls, float(np.mean(counter.its)), int(max(counter.its))))
    data["ladder_ellipsoid"] = rows
    data["phi_ellipsoid"] = timed([(17, 13, p) for p in PHI], "ellipsoid")
    data["phi_sphere"] = timed([(17, 13, p) for p in PHI], "sphere")
    pl = []
    for n in (9, 13, 17, 21, 25):
        nt = (n + 1) // 2 + 2
        d = SpectralDiscretization(np.zeros(3), 1.0, n_r=n, n_theta=nt, n_phi=n,
                                   symmetry="equatorial", nucleus_shape="ellipsoid",
                                   axes=t.AXES, angle=0.2)
        ds = SpectralDiscretization(np.zeros(3), 1.0, n_r=n, n_theta=nt, n_phi=n,
                                    symmetry="equatorial")
        src = t.plummer_source(d.nodes)
        t0 = time.perf_counter()
        u = d.solve_poisson(src)
        tm = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(20):
            ds.solve_poisson(t.plummer_source(ds.nodes))
        ts = (time.perf_counter() - t0) / 20
        pl.append((n, float(np.abs(u - t.plummer(d.nodes)).max()),
                   float(np.abs(ds.solve_poisson(t.plummer_source(ds.nodes))
                                - t.plummer(ds.nodes)).max()),
                   d.mapped.last_iterations[0], tm, ts))
    data["plummer"] = pl
    (ROOT / "docs/figures/spectral_mapped_nucleus.json").write_text(json.dumps(data, indent=1))
    print(json.dumps(data, indent=1))

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    nr = [r[0] for r in LADDER]
    ax[0].semilogy(nr, [r[0] for r in data["ladder_sphere"]], "o-", label="spherical nucleus")
    ax[0].semilogy(nr, [r[0] for r in data["ladder_ellipsoid"]], "s-",
                   label="ellipsoidal nucleus")
    ax[0].set_xlabel("n_r (ladder 9x7x6 ... 25x17x16)")
    ax[0].set_ylabel("max |nu - Phi| / |Phi(0)|")
    ax[0].set_title("homogeneous ellipsoid 1:0.8:0.6, lag 0.2")
    ax[0].legend()
    ax[1].semilogy(PHI, [r[0] for r in data["phi_sphere"]], "o-", label="spherical nucleus")
    ax[1].semilogy(PHI, [r[0] for r in data["phi_ellipsoid"]], "s-",
                   label="ellipsoidal nucleus")
    ax[1].set_xlabel("n_phi (n_r = 17, n_theta = 13)")
    ax[1].set_title("azimuthal resolution")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(ROOT / "docs/figures/spectral_mapped_nucleus.png", dpi=110)


if __name__ == "__main__":
    main()
