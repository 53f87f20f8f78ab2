"""The ``cfframe gw RUN_DIR`` subcommand: strain, energy spectrum and their figures of a run.

Reads ``RUN_DIR/timeseries.h5`` (``t``, ``quadrupole_dot`` (n, 3, 3), root attribute
``UnitMass_in_Msun``), writes ``RUN_DIR/gw.h5`` (see :func:`cfframe.gw.write_gw`) and the
figures ``gw_strain.png`` (as the paper's Fig. 18) and ``gw_spectrum.png`` (Fig. 19: the
spectrum against the Newtonian point-mass law, Hz on the upper axis in the same unit as
``f_Hz``).  Times and frequencies on the command line are in units of the chirp mass
(t/M_ch, M_ch f), as the paper quotes them; the distance in Mpc, angles in degrees.  Exit 2
with one line when the directory, the file or a dataset is missing, or the run has too few
samples for a spectrum; a warning on stderr (and in gw.h5's ``warnings``) when the run has
no radiating quadrupole or the Parseval check fails by more than 1e-3.  ``--json`` prints
the headline numbers as one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ..errors import EXIT_BAD_INPUT, EXIT_OK

__all__ = ["add_parser", "run", "main", "plot_strain", "plot_spectrum", "spectrum_figure",
           "log_binned", "PARSEVAL_TOLERANCE", "RADIATING_THRESHOLD"]

#: The paper's matching time t/M_ch (Sec. V B).
PAPER_MATCH_TIME = 250.0


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``gw`` subcommand on an argparse ``subparsers`` object."""
    sp = subparsers.add_parser(
        "gw", help="GW strain, modes and energy spectrum of a run (gw.h5 and figures)",
        description="Strain h+, hx (Eqs. 54-55) from the run's recorded dQ/dt, and the energy "
                    "spectrum dE/df (Eqs. 56-57, ERRATA) with a quasi-equilibrium inspiral "
                    "attached before the matching time (Eqs. 90-96) and a damped ringdown "
                    "after the end; the l = 2 modes h_2m (SXS layout) and the dimensionless "
                    "strain at a distance and inclination as gwpy-readable series.  Writes "
                    "RUN_DIR/gw.h5, gw_strain.png, gw_spectrum.png.")
    sp.add_argument("run_dir", metavar="RUN_DIR", help="a run directory with timeseries.h5")
    sp.add_argument("--output", metavar="FILE", help="output file (default RUN_DIR/gw.h5)")
    sp.add_argument("--chirp-mass", type=float, metavar="M",
                    help="chirp mass in code units (default: the time series' 'chirp_mass' "
                         "attribute, else the initial data's, else 1, i.e. a binary scene in "
                         "units of M_ch)")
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
    sp.add_argument("--ns-mass", type=float, default=None, metavar="MSUN",
                    help="mass of each of two equal stars in M_sun: sets the mass unit of the "
                         "physical output (seconds, Hz, the strain at a distance, f_Hz and the "
                         "figure's Hz axis alike) to M_u = 2^(-1/5) MSUN / chirp mass; default: "
                         "the run's own unit (UnitMass_in_Msun)")
    sp.add_argument("--distance", type=float, default=100.0, metavar="MPC",
                    help="distance of the observer for the dimensionless strain, in Mpc "
                         "(default 100)")
    sp.add_argument("--inclination", type=float, default=0.0, metavar="DEG",
                    help="inclination of the observer from the z axis (the orbital axis), "
                         "degrees (default 0: face-on)")
    sp.add_argument("--azimuth", type=float, default=0.0, metavar="DEG",
                    help="azimuth of the observer from the x axis, degrees (default 0)")
    sp.add_argument("--gps-start", type=float, default=0.0, metavar="T",
                    help="GPS time in seconds of the run's t = 0 (t0 of the strain series; "
                         "default 0)")
    sp.add_argument("--total-mass", type=float, metavar="M",
                    help="total mass in code units for the modes' geometric units (default: "
                         "the initial data's stars, else M_ch eta^(-3/5))")
    sp.add_argument("--mass-ratio", type=float, metavar="Q",
                    help="mass ratio q = m1/m2 >= 1 recorded with the modes (default: the "
                         "initial data's, else 1)")
    sp.add_argument("--json", action="store_true",
                    help="print the headline numbers as one JSON object on stdout (the "
                         "report lines go to stderr)")
    sp.add_argument("--no-figures", action="store_true", help="write gw.h5 only")
    return sp


#: |int dE/df df / int L dt - 1| above which the Parseval check is reported as failed
PARSEVAL_TOLERANCE = 1e-3
#: mean GW luminosity over the run, (int L dt) / (t_end - t_0), in units of c^5/G
#: (3.63e52 W), at or below which the run is reported as having no radiating quadrupole.
#: A binary at separation 60 M radiates 5e-10, OV1 (quick preset, numerical m = 0 noise of
#: the lattice star) 4.5e-11.
RADIATING_THRESHOLD = 1e-10


def _fail(message: str) -> int:
    print(f"cfframe gw: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _warn(message: str) -> None:
    print(f"cfframe gw: warning: {message}", file=sys.stderr)


def _source_masses(initial_data: dict, chirp_mass: float, total_mass=None, mass_ratio=None):
    """Total mass and mass ratio (q = m1/m2 >= 1) for the modes' metadata, with sources."""
    from .. import gw

    info = initial_data.get("info") or {}
    kind = initial_data.get("kind", "")
    m1 = info.get("qe_star1_isolated_adm_mass")
    m2 = info.get("qe_star2_isolated_adm_mass")
    mt = q = None
    if isinstance(m1, (int, float)) and isinstance(m2, (int, float)) and m1 > 0 and m2 > 0:
        q, q_src = max(m1, m2) / min(m1, m2), "the isolated ADM masses of the initial data"
        mt, mt_src = m1 + m2, "the sum of the stars' isolated ADM masses (initial data)"
    elif kind == "tov_pair" and isinstance(info.get("adm_mass"), (int, float)):
        q, q_src = 1.0, "two equal OV stars (tov_pair)"
        mt, mt_src = 2.0 * float(info["adm_mass"]), "twice the OV star's ADM mass (tov_pair)"
    elif kind in ("tov", "dust_ball") and isinstance(info.get("adm_mass"), (int, float)):
        q, q_src = 1.0, f"a single body ({kind}): no mass ratio"
        mt, mt_src = float(info["adm_mass"]), f"the ADM mass of the {kind} initial data"
    else:
        q, q_src = 1.0, "assumed (equal masses; --mass-ratio to set it)"
    if mass_ratio is not None:
        if not mass_ratio > 0:
            raise ValueError(f"mass ratio must be > 0, got {mass_ratio!r}")
        q, q_src = max(mass_ratio, 1.0 / mass_ratio), "--mass-ratio"
        mt = None
    if total_mass is not None:
        if not total_mass > 0:
            raise ValueError(f"total mass must be > 0, got {total_mass!r}")
        mt, mt_src = float(total_mass), "--total-mass"
    if mt is None:
        mt = gw.total_mass_for(chirp_mass, q)
        mt_src = f"M_ch eta^(-3/5) with M_ch = {chirp_mass:g}, q = {q:g}"
    return gw.BinaryMasses(float(mt), float(q), mt_src, q_src)


def run(args) -> int:
    """Execute ``cfframe gw`` for parsed ``args``; returns the exit code."""
    import json
    import math

    from .. import gw
    from ..io.provenance import jsonable

    as_json = bool(getattr(args, "json", False))
    report = sys.stderr if as_json else sys.stdout

    def say(line: str) -> None:
        print(line, file=report)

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
        say(f"cfframe gw: note: {dropped} rows without quadrupole_dot (NaN) skipped")

    info_id = (ts.initial_data or {}).get("info") or {}
    if args.chirp_mass is not None:
        mch = float(args.chirp_mass)
    elif "chirp_mass" in ts.attrs:
        mch = float(ts.attrs["chirp_mass"])
    elif isinstance(info_id.get("chirp_mass"), (int, float)):
        mch = float(info_id["chirp_mass"])
    else:
        mch = 1.0
    if not mch > 0:
        return _fail(f"chirp mass must be > 0, got {mch!r}")
    try:
        units, mass_convention = gw.gw_units(ts.units, mch, args.ns_mass)
        masses = _source_masses(ts.initial_data or {}, mch, args.total_mass, args.mass_ratio)
        observer = gw.Observer(distance_mpc=float(args.distance),
                               inclination=math.radians(args.inclination),
                               azimuth=math.radians(args.azimuth),
                               gps_start=float(args.gps_start))
        gw.strain_per_code_length(units, observer.distance_mpc)   # checks the distance
    except ValueError as exc:
        return _fail(str(exc))
    relations = {"paper": gw.paper_relations, "newtonian": gw.newtonian_relations,
                 "none": None}[args.inspiral]
    relations = relations(mch) if relations is not None else None
    t_match = float(args.match_time) * mch
    if relations is not None and not (t[0] <= t_match <= t[-1]):
        clipped = float(np.clip(t_match, t[0], t[-1]))
        say(f"cfframe gw: note: match time t/M_ch = {args.match_time:g} is outside the run "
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
            say(f"cfframe gw: note: {exc}; spectrum without an inspiral precursor")
            relations = None
            result = gw.gw_spectrum(t, qd, relations=None, **kwargs)
    except ValueError as exc:
        return _fail(str(exc))
    losses = gw.radiated(t, qd, args.stencil)

    # --- the checks: a radiating quadrupole, Parseval --------------------------------------
    warnings: list[str] = []
    e_run = float(losses.energy[-1])
    mean_lum = e_run / float(t[-1] - t[0])
    radiating = bool(np.isfinite(mean_lum) and mean_lum > RADIATING_THRESHOLD)
    if not radiating:
        warnings.append(
            f"no radiating quadrupole: the run's mean GW luminosity is {mean_lum:.3g} c^5/G "
            f"(int L dt = {e_run:.3g} over t = {t[0]:.6g} .. {t[-1]:.6g}; at most "
            f"{RADIATING_THRESHOLD:g}): its strain, modes and spectrum are zero or numerical "
            f"noise")
    e_lum, e_par = result.energy_luminosity, result.energy_parseval
    rel = e_par / e_lum - 1.0 if e_lum > 0 else float("nan")
    parseval_ok = bool(not np.isfinite(rel) or abs(rel) <= PARSEVAL_TOLERANCE)
    if not parseval_ok:
        warnings.append(
            f"Parseval check failed: int dE/df df = {e_par:.6g} and int L dt = {e_lum:.6g} "
            f"differ by {rel:.2e} (more than {PARSEVAL_TOLERANCE:g}): the uniform grid "
            f"(step {result.info['sample_step']:.4g}) or the stencil does not resolve the "
            f"signal; try a smaller --sample-step")
    for w in warnings:
        _warn(w)

    out = Path(args.output) if args.output else run_dir / "gw.h5"
    scale = gw.strain_per_code_length(units, observer.distance_mpc)
    hp_o, hx_o = gw.polarizations(result.signal_q2, observer.inclination, observer.azimuth)
    peak = float(np.max(np.hypot(hp_o, hx_o))) * scale if hp_o.size else 0.0
    hcp, hcx = gw.polarizations(result.calculated_q2, observer.inclination, observer.azimuth)
    peak_calc = float(np.max(np.hypot(hcp, hcx))) * scale if hcp.size else 0.0
    modes = gw.quadrupole_modes(result.calculated_q2)
    info = result.info
    headline = {
        "run_dir": str(run_dir), "output": str(out), "samples": int(t.size),
        "rows_skipped": dropped,
        "t_start": float(t[0]), "t_end": float(t[-1]),
        "t_start_s": float(t[0]) * units.time_s, "t_end_s": float(t[-1]) * units.time_s,
        "chirp_mass": mch, "mass_unit_msun": units.mass_msun,
        "mass_convention": mass_convention,
        "total_mass": masses.total_mass, "mass_ratio": masses.mass_ratio,
        "stencil_points": args.stencil, "sample_step": info["sample_step"],
        "inspiral": None if relations is None else {
            "relations": relations.name, "match_time": info["match_time"],
            "f_match": info["f_match"], "kappa": info["kappa"], "f_start": info["f_start"]},
        "f_ringdown": info["f_ringdown"], "f_ringdown_hz": info["f_ringdown"] * units.frequency_hz,
        "ringdown_time": info["ringdown_time"],
        "energy_parseval": e_par, "energy_luminosity": e_lum,
        "parseval_relative_difference": rel, "parseval_ok": parseval_ok,
        "radiated_energy": e_run, "mean_luminosity": mean_lum,
        "radiated_angular_momentum_z": float(losses.angular_momentum[-1, 2]),
        "radiating": radiating,
        "distance_mpc": observer.distance_mpc, "inclination_deg": float(args.inclination),
        "azimuth_deg": float(args.azimuth),
        "peak_strain": peak, "peak_strain_calculated": peak_calc,
        "peak_mode_amplitude": {f"{ell},{m}": float(np.max(np.abs(h))) / masses.total_mass
                                if h.size else 0.0 for (ell, m), h in modes.items()},
        "warnings": warnings,
    }
    extra = {"parseval_relative_difference": rel, "parseval_tolerance": PARSEVAL_TOLERANCE,
             "parseval_ok": parseval_ok, "radiating": radiating,
             "radiating_threshold": RADIATING_THRESHOLD,
             "mass_convention": mass_convention,
             "run_UnitMass_in_Msun": ts.units.mass_msun,
             "summary": json.dumps(jsonable(headline))}
    gw.write_gw(out, result, units, chirp_mass=mch, radiated_losses=losses,
                source=str(ts_path), observer=observer, masses=masses, warnings=warnings,
                extra_attrs=extra)
    figures = []
    if not args.no_figures:
        figures.append(plot_strain(result, mch, run_dir / "gw_strain.png"))
        figures.append(plot_spectrum(result, mch, run_dir / "gw_spectrum.png",
                                     relations=relations, units=units,
                                     ns_mass_msun=args.ns_mass))
    headline["figures"] = [str(p) for p in figures]
    say(f"gw: {t.size} samples, t/M_ch = {t[0] / mch:.6g} .. {t[-1] / mch:.6g}, "
        f"stencil {args.stencil} points")
    if relations is not None:
        say(f"  inspiral ({relations.name}) matched at t/M_ch = {info['match_time'] / mch:.6g}:"
            f" M_ch f = {info['f_match'] * mch:.6g}, kappa = {info['kappa']:.4g}, "
            f"starts at M_ch f = {info['f_start'] * mch:.6g}")
    say(f"  ringdown: M_ch f = {info['f_ringdown'] * mch:.6g}, damping time t/M_ch = "
        f"{info['ringdown_time'] / mch:.6g}")
    say(f"  energy: Parseval {e_par:.6g}, int L dt {e_lum:.6g} (relative difference "
        f"{rel:.2e}); radiated during the run {e_run:.6g}, angular momentum "
        f"{losses.angular_momentum[-1, 2]:.6g}")
    say(f"  strain at {observer.distance_mpc:g} Mpc, inclination {args.inclination:g} deg: "
        f"peak {peak:.4g} (calculated part {peak_calc:.4g}); {mass_convention}")
    say(f"  wrote {out}" + "".join(f", {p}" for p in figures))
    if as_json:
        print(json.dumps(jsonable(headline), indent=2))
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
    """h_+ and h_x (times d/M_ch) against t/M_ch, as the paper's Fig. 18, with the
    assembled signal behind it (grey), the calculated part shaded and the matching time
    marked; the time axis covers the calculated signal and a margin of the ends."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    st = result.strain
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
    sig = None
    if result.signal_t is not None and result.signal_q2 is not None:
        from ..gw.strain import _strain_from_q2

        sig = _strain_from_q2(result.signal_q2)
    for k, (ax, h, name) in enumerate(((axes[0], st.h_plus, r"$h_+$"),
                                       (axes[1], st.h_cross, r"$h_\times$"))):
        if sig is not None:
            ax.plot(result.signal_t / chirp_mass, sig[k] / chirp_mass, color="0.65", lw=0.6,
                    label="assembled (inspiral + run + ringdown)")
        ax.axvspan(st.t[0] / chirp_mass, st.t[-1] / chirp_mass, color="C0", alpha=0.06,
                   lw=0)
        ax.plot(st.t / chirp_mass, h / chirp_mass, lw=0.8, color="C0",
                label="calculated signal")
        ax.set_ylabel(f"{name}" + r"$\,d/\mathcal{M}_{ch}$")
        ax.axhline(0.0, color="0.7", lw=0.5)
        if "match_time" in result.info and result.de_df_inspiral is not None:
            ax.axvline(result.info["match_time"] / chirp_mass, color="C1", lw=0.6, ls="--",
                       label="matching time" if k == 0 else None)
    # the calculated span, with a margin that shows where the attached ends begin
    span = float(st.t[-1] - st.t[0])
    axes[1].set_xlim((st.t[0] - 0.1 * span) / chirp_mass, (st.t[-1] + 0.2 * span) / chirp_mass)
    axes[0].legend(fontsize=7, loc="upper left")
    axes[1].set_xlabel(r"$t/\mathcal{M}_{ch}$")
    fig.suptitle("GW strain for an observer on the z axis (Eqs. 54-55)")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _energy_band(x, de_df, lo_fraction=1e-3, hi_fraction=0.999):
    """The frequencies between which the spectrum's energy rises from ``lo_fraction`` to
    ``hi_fraction`` of its total (None if it holds no energy)."""
    y = np.where(np.isfinite(de_df) & (de_df > 0), de_df, 0.0)
    cum = np.cumsum(y)
    if not cum.size or not cum[-1] > 0:
        return None
    cum = cum / cum[-1]
    i0 = int(np.searchsorted(cum, lo_fraction))
    i1 = int(np.searchsorted(cum, hi_fraction))
    return float(x[max(i0, 1)]), float(x[min(i1, x.size - 1)])


def spectrum_figure(result, chirp_mass: float, relations=None, units=None,
                    ns_mass_msun: float | None = None):
    """The matplotlib figure of :func:`plot_spectrum` (not saved, not closed).

    The frequency range is the paper's (from half the precursor's start to three times
    the final frequency) widened to hold 99.8 % of the signal's energy; the vertical range
    is set by the plotted spectra themselves (from 3x their maximum down to a third of
    their 2nd percentile, at most six decades), not by the reference laws.  The upper axis
    is f in Hz for ``units``, the unit ``f_Hz`` of gw.h5 uses:
    f_Hz = (M_ch f) / M_ch x units.frequency_hz.  Without ``units``: two stars of
    ``ns_mass_msun`` (default 1.4) M_sun each.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter

    from .. import gw
    from ..units import Units

    if units is None:
        ns_mass_msun = 1.4 if ns_mass_msun is None else ns_mass_msun
        units, _ = gw.gw_units(Units(1.0), chirp_mass, ns_mass_msun)
    x = result.f * chirp_mass
    info = result.info
    f_end = info.get("f_ringdown", 0.0) * chirp_mass
    if "f_start" in info:
        lo = 0.5 * info["f_start"] * chirp_mass
    else:
        lo = 0.1 * f_end if f_end > 0 else x[1]
    hi = max(3.0 * f_end, 4.0 * lo)
    band = _energy_band(x, result.de_df)
    if band is not None:
        lo, hi = min(lo, band[0] / 1.5), max(hi, band[1] * 1.5)
    lo = max(lo, x[1])
    hi = min(x[-1], hi)
    if not hi > lo:
        lo, hi = x[1], x[-1]
    norm = chirp_mass ** -2
    fig, ax = plt.subplots(figsize=(7, 5))
    plotted = []
    xb, yb = log_binned(x, result.de_df * norm, lo, hi)
    ax.loglog(xb, yb, "k-", lw=1.2, label="this run (with attached ends)")
    plotted.append(yb)
    xb, yb = log_binned(x, result.de_df_calculated * norm, lo, hi)
    ax.loglog(xb, yb, ":", color="C0", lw=1.0, label="calculated signal alone")
    plotted.append(yb)
    if result.de_df_inspiral is not None:
        xb, yb = log_binned(x, result.de_df_inspiral * norm, lo, hi)
        ax.loglog(xb, yb, ":", color="C1", lw=1.0, label="inspiral precursor alone")
        plotted.append(yb)
    xs = np.geomspace(lo, hi, 200)
    newt = gw.newtonian_energy_spectrum(xs / chirp_mass, chirp_mass) * norm
    ax.loglog(xs, newt, "--", color="C2", dashes=(3, 3),
              label="Newtonian point masses, Eq. (91)")
    if relations is not None and relations.name == "paper":
        slope = -relations.slope(xs / chirp_mass) * norm
        good = slope > 0
        ax.loglog(xs[good], slope[good], "--", color="C3", dashes=(8, 3),
                  label="quasi-equilibrium, from Eq. (92)")
    ax.set_xlim(lo, hi)
    data = np.concatenate([np.asarray(y, float) for y in plotted]) if plotted else np.zeros(0)
    data = data[np.isfinite(data) & (data > 0)]
    if data.size:
        top = 3.0 * float(data.max())
        bottom = max(float(np.percentile(data, 2.0)) / 3.0, top * 1e-6)
    else:  # nothing radiated: the reference law sets the scale
        top = 2.0 * float(newt[0])
        bottom = top * 1e-3
    ax.set_ylim(bottom, top)
    ax.set_xlabel(r"$\mathcal{M}_{ch} f_{GW}$")
    ax.set_ylabel(r"$\mathcal{M}_{ch}^{-2}\, dE/df$")
    hz = units.frequency_hz / chirp_mass
    sec = ax.secondary_xaxis("top", functions=(lambda v: v * hz, lambda v: v / hz))
    ticks = [v for v in (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000,
                         50000, 100000) if lo * hz <= v <= hi * hz]
    if len(ticks) >= 2:
        sec.xaxis.set_major_locator(FixedLocator(ticks))
        sec.xaxis.set_major_formatter(ScalarFormatter())
        sec.xaxis.set_minor_formatter(NullFormatter())
    stars = (f", two {ns_mass_msun:g} $M_\\odot$ stars" if ns_mass_msun is not None else "")
    sec.set_xlabel(f"$f_{{GW}}$ [Hz] for $M_u$ = {units.mass_msun:.4g} $M_\\odot${stars}")
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    return fig


def plot_spectrum(result, chirp_mass: float, path, relations=None,
                  ns_mass_msun: float | None = None, units=None) -> Path:
    """M_ch^-2 dE/df against M_ch f, with Eq. (91) and the QE law, as the paper's Fig. 19.

    ``units``: the unit system of the Hz axis (that of ``f_Hz``); without it, two stars of
    ``ns_mass_msun`` (default 1.4) M_sun each.
    """
    import matplotlib.pyplot as plt

    fig = spectrum_figure(result, chirp_mass, relations=relations, units=units,
                          ns_mass_msun=ns_mass_msun)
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
