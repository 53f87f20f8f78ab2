"""The ``cfframe gw RUN_DIR`` subcommand: strain, energy spectrum and their figures of a run.

Reads ``RUN_DIR/timeseries.h5`` (``t``, ``quadrupole_dot`` (n, 3, 3), root attribute
``UnitMass_in_Msun``), writes ``RUN_DIR/gw.h5`` (see :func:`cfframe.gw.write_gw`) and the
figures ``gw_strain.png`` (as the paper's Fig. 18) and ``gw_spectrum.png`` (Fig. 19: the
spectrum against the Newtonian point-mass law, Hz on the upper axis for two 1.4 M_sun stars).
Times and frequencies on the command line are in units of the chirp mass (t/M_ch, M_ch f),
as the paper quotes them.  Exit 2 with one line when the directory, the file or a dataset
is missing, or the run has too few samples for a spectrum.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import EXIT_BAD_INPUT, EXIT_OK

__all__ = ["add_parser", "run", "main", "plot_strain", "plot_spectrum", "log_binned"]

#: The paper's matching time t/M_ch (Sec. V B).
PAPER_MATCH_TIME = 250.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``gw`` subcommand on an argparse ``subparsers`` object."""
    sp = subparsers.add_parser(
        "gw", help="GW strain and energy spectrum of a run (gw.h5 and figures)",
        description="Strain h+, hx for an observer on the z axis (Eqs. 54-55) from the run's "
                    "recorded dQ/dt, and the energy spectrum dE/df (Eqs. 56-57, ERRATA) with a "
                    "quasi-equilibrium inspiral attached before the matching time (Eqs. 90-96) "
                    "and a damped ringdown after the end.  Writes RUN_DIR/gw.h5, "
                    "gw_strain.png, gw_spectrum.png.")
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a run directory with timeseries.h5")
    sp.add_argument("--output", metavar="FILE", help="output file (default RUN_DIR/gw.h5)")
    sp.add_argument("--chirp-mass", type=float, metavar="M",
                    help="chirp mass in code units (default: the time series' 'chirp_mass' "
                         "attribute, else 1, i.e. a binary scene in units of M_ch)")
    sp.add_argument("--inspiral", choices=("paper", "newtonian", "none"), default="paper",
                    help="E(f), r(f) relations of the attached inspiral: the paper's fits "
                         "Eqs. (92)-(93), the Newtonian point-mass ones, or none")
    sp.add_argument("--match-time", type=float, default=PAPER_MATCH_TIME, metavar="T",
                    help="t/M_ch where the inspiral is matched to the calculated signal "
                         "(default 250, the paper's; clipped to the run)")
    sp.add_argument("--f-start", type=float, metavar="F",
                    help="M_ch f_GW at which the attached inspiral starts (default f_match/3)")
    sp.add_argument("--ringdown-cycles", type=float, default=3.0, metavar="C",
                    help="damping time of the ringdown tail in GW cycles (default 3)")
    sp.add_argument("--taper-cycles", type=float, default=2.0, metavar="C",
                    help="Planck taper at the start of the signal, in GW cycles (default 2)")
    sp.add_argument("--stencil", type=int, choices=(3, 5), default=5,
                    help="points of the finite-difference stencil (default 5: 4th order)")
    sp.add_argument("--sample-step", type=float, metavar="DT",
                    help="step of the uniform grid for the FFT, code units (default: the "
                         "run's median step)")
    sp.add_argument("--ns-mass", type=float, default=1.4, metavar="MSUN",
                    help="mass of each star for the Hz axis of the figure (default 1.4)")
    sp.add_argument("--no-figures", action="store_true", help="write gw.h5 only")
    return sp


def _fail(message: str) -> int:
    print(f"cfframe gw: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def run(args) -> int:
    """Execute ``cfframe gw`` for parsed ``args``; returns the exit code."""
    from .. import gw

    run_dir = Path(args.run_dir)
    if not run_dir.is_dir():
        return _fail(f"no run directory {run_dir}")
    ts_path = run_dir / "timeseries.h5"
    if not ts_path.is_file():
        return _fail(f"{ts_path}: no such file (not a run directory?)")
    try:
        ts = gw.read_gw_input(ts_path)
    except (OSError, ValueError) as exc:
        return _fail(str(exc))
    finite = np.all(np.isfinite(ts.quadrupole_dot), axis=(1, 2)) & np.isfinite(ts.t)
    t, qd = ts.t[finite], ts.quadrupole_dot[finite]
    dropped = int((~finite).sum())
    if t.size < gw.MIN_SPECTRUM_SAMPLES:
        return _fail(f"{ts_path} has {t.size} finite samples of quadrupole_dot"
                     f"{f' ({dropped} NaN rows dropped)' if dropped else ''}; a spectrum needs "
                     f"at least {gw.MIN_SPECTRUM_SAMPLES}")
    if np.any(np.diff(t) <= 0):
        i = int(np.argmax(np.diff(t) <= 0)) + 1
        return _fail(f"{ts_path}: t is not strictly increasing at row {i}")
    if dropped:
        print(f"cfframe gw: note: {dropped} rows without quadrupole_dot (NaN) skipped")

    mch = args.chirp_mass if args.chirp_mass is not None else float(ts.attrs.get("chirp_mass",
                                                                                 1.0))
    if not mch > 0:
        return _fail(f"chirp mass must be > 0, got {mch!r}")
    relations = {"paper": gw.paper_relations, "newtonian": gw.newtonian_relations,
                 "none": None}[args.inspiral]
    relations = relations(mch) if relations is not None else None
    t_match = float(args.match_time) * mch
    if relations is not None and not (t[0] <= t_match <= t[-1]):
        clipped = float(np.clip(t_match, t[0], t[-1]))
        print(f"cfframe gw: note: match time t/M_ch = {args.match_time:g} is outside the run "
              f"[{t[0] / mch:g}, {t[-1] / mch:g}]; matching at {clipped / mch:g}")
        t_match = clipped
    kwargs = dict(match_time=t_match, ringdown_cycles=args.ringdown_cycles,
                  taper_cycles=args.taper_cycles, points=args.stencil,
                  sample_step=args.sample_step,
                  f_start=None if args.f_start is None else args.f_start / mch)
    try:
        try:
            result = gw.gw_spectrum(t, qd, relations=relations, **kwargs)
        except gw.AttachmentError as exc:
            print(f"cfframe gw: note: {exc}; spectrum without an inspiral precursor")
            relations = None
            result = gw.gw_spectrum(t, qd, relations=None, **kwargs)
    except ValueError as exc:
        return _fail(str(exc))
    losses = gw.radiated(t, qd, args.stencil)
    out = Path(args.output) if args.output else run_dir / "gw.h5"
    gw.write_gw(out, result, ts.units, chirp_mass=mch, radiated_losses=losses,
                source=str(ts_path))
    figures = []
    if not args.no_figures:
        figures.append(plot_strain(result, mch, run_dir / "gw_strain.png"))
        figures.append(plot_spectrum(result, mch, run_dir / "gw_spectrum.png",
                                     relations=relations, ns_mass_msun=args.ns_mass))
    info = result.info
    print(f"gw: {t.size} samples, t/M_ch = {t[0] / mch:.6g} .. {t[-1] / mch:.6g}, "
          f"stencil {args.stencil} points")
    if relations is not None:
        print(f"  inspiral ({relations.name}) matched at t/M_ch = {info['match_time'] / mch:.6g}:"
              f" M_ch f = {info['f_match'] * mch:.6g}, kappa = {info['kappa']:.4g}, "
              f"starts at M_ch f = {info['f_start'] * mch:.6g}")
    print(f"  ringdown: M_ch f = {info['f_ringdown'] * mch:.6g}, damping time t/M_ch = "
          f"{info['ringdown_time'] / mch:.6g}")
    rel = (result.energy_parseval / result.energy_luminosity - 1.0
           if result.energy_luminosity > 0 else float("nan"))
    print(f"  energy: Parseval {result.energy_parseval:.6g}, "
          f"int L dt {result.energy_luminosity:.6g} (relative difference {rel:.2e}); "
          f"radiated during the run "
          f"{losses.energy[-1]:.6g}, angular momentum {losses.angular_momentum[-1, 2]:.6g}")
    print(f"  wrote {out}" + "".join(f", {p}" for p in figures))
    return EXIT_OK


# ----------------------------------------------------------------------------------------
# Figures
# ----------------------------------------------------------------------------------------
def log_binned(f, y, lo: float, hi: float, width: float = 0.02):
    """Averages of ``y`` in bins of constant width in ln f between lo and hi."""
    edges = np.exp(np.arange(np.log(lo), np.log(hi) + width, width))
    idx = np.digitize(f, edges) - 1
    ok = (idx >= 0) & (idx < len(edges) - 1)
    sums = np.bincount(idx[ok], weights=y[ok], minlength=len(edges) - 1)
    counts = np.bincount(idx[ok], minlength=len(edges) - 1)
    fs = np.bincount(idx[ok], weights=f[ok], minlength=len(edges) - 1)
    keep = counts > 0
    return fs[keep] / counts[keep], sums[keep] / counts[keep]


def plot_strain(result, chirp_mass: float, path) -> Path:
    """h_+ and h_x (times d/M_ch) against t/M_ch, as the paper's Fig. 18."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = result.strain
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    for ax, h, name in ((axes[0], st.h_plus, r"$h_+$"), (axes[1], st.h_cross, r"$h_\times$")):
        ax.plot(st.t / chirp_mass, h / chirp_mass, lw=0.8)
        ax.set_ylabel(f"{name}" + r"$\,d/\mathcal{M}_{ch}$")
        ax.axhline(0.0, color="0.7", lw=0.5)
    axes[1].set_xlabel(r"$t/\mathcal{M}_{ch}$")
    fig.suptitle("GW strain for an observer on the z axis (Eqs. 54-55)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_spectrum(result, chirp_mass: float, path, relations=None,
                  ns_mass_msun: float = 1.4) -> Path:
    """M_ch^-2 dE/df against M_ch f, with Eq. (91) and the QE law, as the paper's Fig. 19."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import gw

    x = result.f * chirp_mass
    info = result.info
    f_end = info.get("f_ringdown", 0.0) * chirp_mass
    if "f_start" in info:
        lo = 0.5 * info["f_start"] * chirp_mass
    else:
        lo = 0.1 * f_end if f_end > 0 else x[1]
    lo = max(lo, x[1])
    hi = min(x[-1], max(3.0 * f_end, 4.0 * lo))
    norm = chirp_mass ** -2
    fig, ax = plt.subplots(figsize=(7, 5))
    xb, yb = log_binned(x, result.de_df * norm, lo, hi)
    ax.loglog(xb, yb, "k-", lw=1.2, label="this run (with attached ends)")
    xb, yb = log_binned(x, result.de_df_calculated * norm, lo, hi)
    ax.loglog(xb, yb, ":", color="C0", lw=1.0, label="calculated signal alone")
    if result.de_df_inspiral is not None:
        xb, yb = log_binned(x, result.de_df_inspiral * norm, lo, hi)
        ax.loglog(xb, yb, ":", color="C1", lw=1.0, label="inspiral precursor alone")
    xs = np.geomspace(lo, hi, 200)
    ax.loglog(xs, gw.newtonian_energy_spectrum(xs / chirp_mass, chirp_mass) * norm, "--",
              color="C2", dashes=(3, 3), label="Newtonian point masses, Eq. (91)")
    if relations is not None and relations.name == "paper":
        slope = -relations.slope(xs / chirp_mass) * norm
        good = slope > 0
        ax.loglog(xs[good], slope[good], "--", color="C3", dashes=(8, 3),
                  label="quasi-equilibrium, from Eq. (92)")
    ax.set_xlim(lo, hi)
    ymax = np.nanmax(gw.newtonian_energy_spectrum(np.array([lo]) / chirp_mass, chirp_mass)) \
        * norm * 2
    ax.set_ylim(ymax * 1e-3, ymax)
    ax.set_xlabel(r"$\mathcal{M}_{ch} f_{GW}$")
    ax.set_ylabel(r"$\mathcal{M}_{ch}^{-2}\, dE/df$")
    hz = gw.hz_per_inverse_chirp_mass(ns_mass_msun)
    sec = ax.secondary_xaxis("top", functions=(lambda v: v * hz, lambda v: v / hz))
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    ticks = [v for v in (50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000)
             if lo * hz <= v <= hi * hz]
    sec.xaxis.set_major_locator(FixedLocator(ticks))
    sec.xaxis.set_major_formatter(ScalarFormatter())
    sec.xaxis.set_minor_formatter(NullFormatter())
    sec.set_xlabel(f"$f_{{GW}}$ [Hz] for two {ns_mass_msun:g} $M_\\odot$ stars")
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    """Stand-alone entry (``python -m cfframe.cli.gw RUN_DIR``)."""
    parser = argparse.ArgumentParser(prog="cfframe")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parser(sub)
    return run(parser.parse_args(["gw", *(sys.argv[1:] if argv is None else argv)]))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
