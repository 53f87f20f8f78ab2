"""``cfframe qe-sequence``: a sequence of quasi-equilibrium binaries, its table and figures.

Every configuration continues from the previous one (``solve_binary(start=...)``); the
sequence stops cleanly at the first configuration that has no solution (mass shedding,
contact) or does not converge, with the reason and the last converged configuration's
mass-shedding indicator chi.  Separations on the command line are in units of the chirp
mass M_ch of the isolated ADM masses, between the stars' centres (enthalpy maxima) or
between their barycentres (``--separation-kind``).  Writes into ``--out DIR``:

* ``sequence.csv`` — one row per configuration (written after every configuration), the
  quantities in units of M_ch and in raw code units (G = c = 1, the EOS's units), ``#``
  comment lines at the top stating the units and parameters;
* ``sequence.json`` — the parameters, the outcome (stop reason, last chi), the E(f) fit
  and the break frequency;
* ``qe_sequence_separation.png``, ``qe_sequence_omega.png``, ``qe_sequence_energy.png``.

Exit 2 with one line for bad input (an unparsable ``--separations`` or ``--resolution``,
an unknown flow or EOS, a compactness above the stable maximum, an existing table without
``--overwrite``); exit 3 when not even the first configuration converges.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from ..errors import EXIT_BAD_INPUT, EXIT_FIELD_SOLVE, EXIT_OK
from ..gw.sequence_energy import BREAK_FRACTION

__all__ = ["add_parser", "run", "parse_separations", "parse_resolution", "write_csv",
           "write_figures", "sequence_numbers", "CSV_COLUMNS"]


def add_parser(subparsers) -> argparse.ArgumentParser:
    sp = subparsers.add_parser(
        "qe-sequence", help="a sequence of quasi-equilibrium binaries (table and figures)",
        description="Quasi-equilibrium binary neutron stars (conformal flatness, helical "
                    "symmetry) at decreasing separation, each continued from the previous "
                    "one; stops cleanly at mass shedding.  Separations in units of the "
                    "chirp mass.  Writes DIR/sequence.csv, sequence.json and figures.")
    sp.add_argument("--eos", default="polytrope", help="EOS plugin (default polytrope)")
    sp.add_argument("--gamma", type=float, default=None, help="polytropic Gamma (default: "
                    "the EOS's, 2 for polytrope)")
    sp.add_argument("--k", type=float, default=None, help="polytropic constant k (default: "
                    "the EOS's, 1 for polytrope)")
    sp.add_argument("--eos-option", action="append", default=[], metavar="KEY=VALUE",
                    help="another option of the EOS plugin (repeatable; value as TOML)")
    sp.add_argument("--compactness", type=float, default=0.14,
                    help="areal compactness M/R of star 1 in isolation (default 0.14)")
    sp.add_argument("--mass-ratio", type=float, default=1.0, metavar="Q",
                    help="q = M2/M1 of the isolated ADM masses (default 1)")
    sp.add_argument("--separations", default="26:19.5:0.5", metavar="START:STOP:STEP|A,B,..",
                    help="separations in units of M_ch: START:STOP:STEP (STOP included when "
                         "reached) or a comma list (default 26:19.5:0.5)")
    sp.add_argument("--separation-kind", default="centers", metavar="centers|barycenters",
                    help="between the stars' centres (enthalpy maxima; default) or their "
                         "centres of mass")
    sp.add_argument("--flow", default="irrotational", help="irrotational (default) or "
                    "corotating")
    sp.add_argument("--resolution", default="17x13x12", metavar="NRxNTHxNPHI",
                    help="spectral points per domain (default 17x13x12, the paper's)")
    sp.add_argument("--star-grid", default=None, metavar="NRxNMUxNPHI",
                    help="each star's surface-fitted quadrature (default: from Psi's "
                         "degree, 16x10x36; docs/quasi-equilibrium.md)")
    sp.add_argument("--tolerance", type=float, default=1e-7,
                    help="relative change of the enthalpy between iterations at which a "
                         "configuration has converged (default 1e-7)")
    sp.add_argument("--max-iterations", type=int, default=200,
                    help="iterations per configuration (default 200)")
    sp.add_argument("--break-fraction", type=float, default=BREAK_FRACTION, metavar="F",
                    help="break frequency: where dE/df falls to F of the Newtonian value "
                         "(default 0.5)")
    sp.add_argument("--ns-mass", type=float, default=1.4, metavar="MSUN",
                    help="mass of star 1 in M_sun for the Hz column (default 1.4)")
    sp.add_argument("--out", metavar="DIR", default="runs/qe-sequence",
                    help="output directory (default runs/qe-sequence)")
    sp.add_argument("--overwrite", action="store_true", help="replace an existing table")
    sp.add_argument("--no-figures", action="store_true", help="write the table only")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    return sp


def _fail(message: str) -> int:
    print(f"cfframe qe-sequence: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


# ----------------------------------------------------------------------------------------
# parsing
# ----------------------------------------------------------------------------------------
def parse_separations(text: str) -> list[float]:
    """``"26:19.5:0.5"`` (START:STOP:STEP, STEP > 0, towards STOP, STOP included when it is
    reached within 1e-9 of a step) or ``"26,24,22.5"``; ValueError with one line."""
    s = str(text).strip()
    if not s:
        raise ValueError("--separations is empty")
    try:
        if ":" in s:
            parts = s.split(":")
            if len(parts) != 3:
                raise ValueError
            a, b, step = (float(p) for p in parts)
            if not all(math.isfinite(v) for v in (a, b, step)) or step <= 0:
                raise ValueError
            n = int(math.floor(abs(a - b) / step + 1e-9)) + 1
            sign = -1.0 if b < a else 1.0
            vals = [a + sign * i * step for i in range(n)]
        else:
            vals = [float(p) for p in s.split(",")]
    except ValueError:
        raise ValueError(f"--separations {text!r}: expected START:STOP:STEP with STEP > 0 "
                         f"(e.g. 26:19.5:0.5) or a comma list of numbers") from None
    if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
        raise ValueError(f"--separations {text!r}: separations must be positive")
    if len(vals) > 10000:
        raise ValueError(f"--separations {text!r}: {len(vals)} configurations (max 10000)")
    return vals


def parse_resolution(text: str, option: str = "--resolution") -> tuple[int, int, int]:
    """``"9x7x6"`` -> (9, 7, 6); ValueError with one line naming ``option``."""
    try:
        n = tuple(int(p) for p in str(text).lower().split("x"))
        if len(n) != 3 or min(n) < 1:
            raise ValueError
    except ValueError:
        example = "17x13x12" if option == "--resolution" else "16x10x36"
        raise ValueError(f"{option} {text!r}: expected three counts AxBxC, e.g. {example}"
                         ) from None
    return n  # type: ignore[return-value]


def _eos_options(args) -> dict:
    import tomllib

    opts = {}
    if args.gamma is not None:
        opts["gamma"] = args.gamma
    if args.k is not None:
        opts["k"] = args.k
    for item in args.eos_option:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--eos-option {item!r}: expected KEY=VALUE")
        try:
            opts[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            opts[key.strip()] = value
    return opts


# ----------------------------------------------------------------------------------------
# the table
# ----------------------------------------------------------------------------------------
def _scaled(row, mch):
    """The columns in units of M_ch (NaN for a stopped row)."""
    g = row.get
    nan = float("nan")
    om = g("omega", nan)
    return {
        "separation_over_Mch": g("separation", nan) / mch,
        "separation_barycenters_over_Mch": g("separation_barycenters", nan) / mch,
        "omega_times_Mch": om * mch,
        "f_gw_times_Mch": om / math.pi * mch,
        "adm_mass_over_Mch": g("adm_mass", nan) / mch,
        "komar_mass_over_Mch": g("komar_mass", nan) / mch,
        "J_over_Mch2": g("angular_momentum", nan) / mch ** 2,
        "binding_energy_over_Mch": g("binding_energy", nan) / mch,
        "orbital_period_over_Mch": g("orbital_period", nan) / mch,
    }


#: raw (code-unit) columns taken from the rows as they are
_RAW = ("separation", "separation_barycenters", "omega", "adm_mass", "komar_mass",
        "angular_momentum", "binding_energy", "orbital_period", "virial_error",
        "star1_baryon_mass", "star2_baryon_mass", "star1_isolated_adm_mass",
        "star2_isolated_adm_mass", "star1_central_density", "star2_central_density",
        "star1_central_enthalpy", "star2_central_enthalpy", "star1_a2_over_a1",
        "star1_a3_over_a1", "star2_a2_over_a1", "star2_a3_over_a1", "star1_chi",
        "star2_chi", "star1_center_x", "star2_center_x", "star1_barycenter_x",
        "star2_barycenter_x", "axis_x", "iterations", "residual", "wall_time", "solves",
        "iterations_total", "wall_time_total")

CSV_COLUMNS = (("index", "status", "target_separation_over_Mch")
               + tuple(_scaled({}, 1.0))
               + ("dE_df_over_Mch2", "dE_df_over_newtonian", "first_law_energy_over_Mch",
                  "dE_df_first_law_over_Mch2", "dE_df_first_law_over_newtonian", "f_gw_Hz")
               + _RAW + ("stop_reason",))


def write_csv(rows, path, chirp_mass: float, header: dict | None = None,
              hz_per_inverse_mch: float | None = None) -> Path:
    """``sequence.csv``: ``#`` lines (units, ``header`` items), then one row per
    configuration (a stopped row last, with its reason)."""
    from ..gw import sequence_energy as se

    mch = float(chirp_mass)
    conv = [r for r in rows if r.get("status") == "converged"]
    om = np.array([r["omega"] for r in conv])
    f = om / math.pi
    eb = np.array([r["binding_energy"] for r in conv])
    jz = np.array([r["angular_momentum"] for r in conv])
    slope = se.sequence_energy_slope(f, eb) / mch ** 2
    fl_e = se.first_law_energy(f, om, jz) / mch
    fl_slope = se.first_law_slope(f, om, jz) / mch ** 2
    newt = np.pi ** (2 / 3) / 3.0 * (f * mch) ** (-1 / 3) if f.size else f
    path = Path(path)
    lines = [
        "# cfframe qe-sequence: quasi-equilibrium binary sequence",
        "# units: G = c = 1 and the EOS's units (code units); *_over_Mch, *_times_Mch, "
        "*_over_Mch2: in units of the chirp mass M_ch = mu^(3/5) M_t^(2/5) of the "
        "isolated ADM masses",
        f"# M_ch = {mch!r} (code units)",
        "# separation: coordinate distance of the stars' centres (enthalpy maxima); "
        "separation_barycenters: of their centres of mass (rho_* weighted)",
        "# f_gw = omega/pi; binding_energy = M_ADM - M1 - M2 (isolated ADM masses); J = "
        "angular_momentum (z); dE_df_over_Mch2 = -dE_b/df_gw / M_ch^2 by finite "
        "differences along the sequence; dE_df_over_newtonian: its ratio to Eq. (91)",
        "# first_law_energy_over_Mch: E - E(first row) from the first law dM = Omega dJ; "
        "dE_df_first_law_over_Mch2 = -Omega dJ/df_gw / M_ch^2",
        "# chi: mass-shedding indicator (1 for a sphere, 0 at the cusp); wall_time in s",
    ]
    for k, v in (header or {}).items():
        lines.append(f"# {k} = {v}")
    with path.open("w", newline="") as fh:
        fh.write("\n".join(lines) + "\n")
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        w.writeheader()
        j = 0
        for r in rows:
            out = {"index": r.get("index"), "status": r.get("status"),
                   "target_separation_over_Mch": r.get("target_separation", float("nan"))
                   / mch, **_scaled(r, mch)}
            if r.get("status") == "converged":
                out["dE_df_over_Mch2"] = slope[j]
                out["dE_df_over_newtonian"] = slope[j] / newt[j]
                out["first_law_energy_over_Mch"] = fl_e[j]
                out["dE_df_first_law_over_Mch2"] = fl_slope[j]
                out["dE_df_first_law_over_newtonian"] = fl_slope[j] / newt[j]
                j += 1
            hz = hz_per_inverse_mch
            out["f_gw_Hz"] = out["f_gw_times_Mch"] * hz if hz else float("nan")
            for k in _RAW:
                if k in r:
                    out[k] = r[k]
            out["stop_reason"] = r.get("stop_reason", "")
            w.writerow({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v)
                        for k, v in out.items()})
    return path


# ----------------------------------------------------------------------------------------
# figures
# ----------------------------------------------------------------------------------------
def sequence_numbers(rows, chirp_mass: float, break_fraction: float = BREAK_FRACTION
                     ) -> tuple[dict, dict]:
    """The E(f) fits (:func:`~cfframe.gw.sequence_energy.energy_fit`,
    free constant) of E_b = M_ADM - M1 - M2 ("energy") and of the first-law energy
    ("first_law"), and their break frequencies: (fits, numbers); both empty below 3
    converged configurations."""
    from ..gw import sequence_energy as se

    mch = float(chirp_mass)
    conv = [r for r in rows if r.get("status") == "converged"]
    fits: dict = {}
    info: dict = {"break_fraction": break_fraction}
    if len(conv) < 3:
        return fits, info
    om = np.array([r["omega"] for r in conv])
    f = om / math.pi
    eb = np.array([r["binding_energy"] for r in conv])
    fl = se.first_law_energy(f, om, np.array([r["angular_momentum"] for r in conv]))
    for key, e in (("energy", eb), ("first_law", fl)):
        fit = fits[key] = se.energy_fit(f, e, mch)
        fb = se.break_frequency(fit, break_fraction)
        inside = bool(math.isfinite(fb) and f.min() * mch <= fb <= f.max() * mch)
        info.update({f"{key}_fit_c0": fit.c0, f"{key}_fit_c1": fit.c1,
                     f"{key}_fit_c2": fit.c2, f"{key}_fit_rms": fit.rms,
                     f"{key}_break_frequency_times_Mch": fb,
                     f"{key}_break_frequency_in_range": inside})
    return fits, info


def write_figures(rows, out_dir, chirp_mass: float, *, break_fraction: float = BREAK_FRACTION,
                  title: str = "") -> tuple[list[Path], dict]:
    """The three figures; returns (paths, :func:`sequence_numbers`' numbers)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..gw import sequence_energy as se

    mch = float(chirp_mass)
    conv = [r for r in rows if r.get("status") == "converged"]
    out_dir = Path(out_dir)
    paths: list[Path] = []
    if not conv:
        return paths, {}
    d = np.array([r["separation"] for r in conv]) / mch
    om = np.array([r["omega"] for r in conv]) * mch
    madm = np.array([r["adm_mass"] for r in conv]) / mch
    jz = np.array([r["angular_momentum"] for r in conv]) / mch ** 2
    f = om / np.pi                                       # M_ch f_GW
    eb = np.array([r["binding_energy"] for r in conv]) / mch
    m1, m2 = conv[0]["star1_isolated_adm_mass"], conv[0]["star2_isolated_adm_mass"]
    stop = rows[-1].get("stop_reason") if rows and rows[-1].get("status") == "stopped" \
        else None
    kind = conv[0].get("separation_kind", "centers")
    xlabel_d = r"$d/\mathcal{M}_{ch}$ (centres)" if kind == "centers" else \
        r"$d/\mathcal{M}_{ch}$ (centres; requested between barycentres)"
    style = dict(marker="o", ms=4, lw=1)

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(6, 7.5))
    for ax, y, lab in ((axes[0], om, r"$\Omega\,\mathcal{M}_{ch}$"),
                       (axes[1], madm, r"$M_{ADM}/\mathcal{M}_{ch}$"),
                       (axes[2], jz, r"$J/\mathcal{M}_{ch}^2$")):
        ax.plot(d, y, **style)
        ax.set_ylabel(lab)
    axes[2].set_xlabel(xlabel_d)
    axes[0].invert_xaxis()
    fig.suptitle(title or "quasi-equilibrium sequence", fontsize=10)
    fig.tight_layout()
    paths.append(out_dir / "qe_sequence_separation.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(6, 7.5))
    for ax, y, lab in ((axes[0], d, xlabel_d),
                       (axes[1], madm, r"$M_{ADM}/\mathcal{M}_{ch}$"),
                       (axes[2], jz, r"$J/\mathcal{M}_{ch}^2$")):
        ax.plot(om, y, **style)
        ax.set_ylabel(lab)
    axes[2].set_xlabel(r"$\Omega\,\mathcal{M}_{ch}$")
    fig.suptitle(title or "quasi-equilibrium sequence", fontsize=10)
    fig.tight_layout()
    paths.append(out_dir / "qe_sequence_omega.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    # E_b(f) and dE/df with the break frequency
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6.5, 7.5))
    lo, hi = 0.9 * f.min(), 1.1 * f.max()
    xs = np.linspace(lo, hi, 300)
    fl = se.first_law_energy(f / mch, om / mch, jz * mch ** 2) / mch
    fits, info = sequence_numbers(rows, mch, break_fraction)
    ax = axes[0]
    ax.plot(f, eb, "o", ms=4, color="C0", label=r"sequence: $M_{ADM} - M_1 - M_2$")
    if "first_law" in fits:
        # the first-law energy's constant from its own fit (c0 = 0: the paper's form)
        ax.plot(f, fl - fits["first_law"].c0, "s", ms=3, mfc="none", color="C2",
                label=r"first law $\int\Omega\,dJ$ (constant from its fit)")
        ax.plot(xs, fits["first_law"].binding_energy(xs) - fits["first_law"].c0, "C2-",
                lw=0.8, label="fit (first law)")
    ax.plot(xs, -0.5 * np.pi ** (2 / 3) * xs ** (2 / 3), "k--", lw=0.8,
            label="Newtonian (Eq. 90)")
    ax.plot(xs, se.pn1_binding_energy(xs / mch, m1, m2) / mch, "k:", lw=0.8,
            label="1PN point masses")
    if "energy" in fits:
        ax.plot(xs, fits["energy"].binding_energy(xs), "C0-", lw=0.8,
                label="fit, form of Eq. (92) + const")
    ax.set_ylabel(r"$E_b/\mathcal{M}_{ch}$")
    ax.legend(fontsize=7)
    ax = axes[1]
    newt = np.pi ** (2 / 3) / 3.0 * xs ** (-1 / 3)
    if f.size >= 2:
        ax.plot(f, se.sequence_energy_slope(f / mch, eb * mch) / mch ** 2, "o", ms=4,
                color="C0", label=r"$-dE_b/df$ (finite differences)")
        ax.plot(f, se.first_law_slope(f / mch, om / mch, jz * mch ** 2) / mch ** 2, "s",
                ms=3, mfc="none", color="C2", label=r"$-\Omega\,dJ/df$ (first law)")
    ax.plot(xs, newt, "k--", lw=0.8, label="Newtonian (Eq. 91)")
    ax.plot(xs, se.pn1_energy_slope(xs / mch, m1, m2) / mch ** 2, "k:", lw=0.8,
            label="1PN point masses")
    ax.plot(xs, break_fraction * newt, color="0.6", lw=0.6,
            label=f"{break_fraction:g} x Newtonian")
    for key, color in (("energy", "C0"), ("first_law", "C2")):
        if key not in fits:
            continue
        fit = fits[key]
        fb = info[f"{key}_break_frequency_times_Mch"]
        inside = info[f"{key}_break_frequency_in_range"]
        ax.plot(xs, fit.energy_spectrum(xs), "-", color=color, lw=0.8,
                label=f"from the fit ({key.replace('_', ' ')})")
        if math.isfinite(fb):
            ax.axvline(fb, color=color, lw=0.8, ls="-.",
                       label=rf"break ({key.replace('_', ' ')}): "
                             rf"$\mathcal{{M}}_{{ch}} f$ = {fb:.4g}"
                             + ("" if inside else " (extrapolated)"))
    ax.set_xlabel(r"$\mathcal{M}_{ch} f_{GW} = \Omega\,\mathcal{M}_{ch}/\pi$")
    ax.set_ylabel(r"$\mathcal{M}_{ch}^{-2}\,dE/df_{GW}$")
    top = 1.6 * float(np.pi ** (2 / 3) / 3.0 * lo ** (-1 / 3))
    pts = [ln.get_ydata() for ln in ax.get_lines() if ln.get_linestyle() == "None"]
    ymin = min([-0.25 * top] + [1.1 * float(np.nanmin(y)) for y in pts if np.size(y)])
    ax.set_ylim(ymin, top)
    ax.axhline(0.0, color="0.8", lw=0.5)
    ax.legend(fontsize=7)
    sup = title or "quasi-equilibrium sequence"
    if stop:
        sup += "\n(stopped: " + (stop if len(stop) < 70 else stop[:67] + "...") + ")"
    fig.suptitle(sup, fontsize=9)
    fig.tight_layout()
    paths.append(out_dir / "qe_sequence_energy.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths, info


# ----------------------------------------------------------------------------------------
# the command
# ----------------------------------------------------------------------------------------
def run(args) -> int:
    from .. import registry
    from ..errors import SceneError
    from ..initial_data.quasi_equilibrium import sequence as seq
    from ..initial_data.quasi_equilibrium.solver import FLOWS, QEError, tov_for_baryon_mass
    from ..units import MSUN_S, chirp_mass

    try:
        seps_mch = parse_separations(args.separations)
        res = parse_resolution(args.resolution)
        grid = None if args.star_grid is None else parse_resolution(args.star_grid,
                                                                     "--star-grid")
        eos_opts = _eos_options(args)
    except ValueError as exc:
        return _fail(str(exc))
    if args.separation_kind not in seq.SEPARATION_KINDS:
        return _fail(f"--separation-kind {args.separation_kind!r}: expected one of "
                     f"{', '.join(seq.SEPARATION_KINDS)}")
    if args.flow not in FLOWS:
        return _fail(f"--flow {args.flow!r}: expected one of {', '.join(FLOWS)}")
    for name, v in (("--compactness", args.compactness), ("--mass-ratio", args.mass_ratio),
                    ("--tolerance", args.tolerance), ("--ns-mass", args.ns_mass)):
        if not (math.isfinite(v) and v > 0):
            return _fail(f"{name} {v!r}: must be a finite positive number")
    if not 0.0 < args.break_fraction < 1.0:
        return _fail(f"--break-fraction {args.break_fraction!r}: must be in (0, 1)")
    if args.max_iterations < 1:
        return _fail(f"--max-iterations {args.max_iterations!r}: must be >= 1")
    out = Path(args.out)
    if not str(args.out).strip():
        return _fail("--out '': give a directory")
    if (out / "sequence.csv").exists() and not args.overwrite:
        return _fail(f"{out / 'sequence.csv'} exists (use --overwrite to replace it)")
    try:
        eos = registry.create("eos", args.eos, eos_opts, where="eos")
        fs = registry.create("field_solver", "spectral",
                             {"symmetry": "equatorial", "n_r": res[0], "n_theta": res[1],
                              "n_phi": res[2]}, where="field_solver")
    except SceneError as exc:
        return _fail(str(exc))
    try:
        mb = seq.binary_baryon_masses(eos, args.compactness, args.mass_ratio)
        iso = [tov_for_baryon_mass(eos, m) for m in mb]
    except QEError as exc:
        return _fail(str(exc))
    m1, m2 = iso[0].adm_mass, iso[1].adm_mass
    mch = chirp_mass(m1, m2)
    seps = [s * mch for s in seps_mch]
    touch = iso[0].radius + iso[1].radius
    if seps[0] <= touch:
        return _fail(f"--separations: the first, {seps_mch[0]:g} M_ch = {seps[0]:.6g}, is "
                     f"not larger than the isolated stars' radii summed ({touch / mch:.6g} "
                     f"M_ch): the stars would touch")
    out.mkdir(parents=True, exist_ok=True)
    hz = 1.0 / (args.ns_mass * mch / m1 * MSUN_S)
    header = {"eos": f"{args.eos} {json.dumps(eos_opts)}", "flow": args.flow,
              "compactness_star1": args.compactness, "mass_ratio_q": args.mass_ratio,
              "baryon_masses": f"{mb[0]!r} {mb[1]!r}",
              "isolated_adm_masses": f"{m1!r} {m2!r}",
              "separation_kind": args.separation_kind,
              "resolution": "x".join(map(str, res)), "tolerance": args.tolerance,
              "star_grid": "default" if grid is None else "x".join(map(str, grid)),
              "f_gw_Hz": f"for star 1 of {args.ns_mass:g} M_sun"}
    title = (f"{args.eos} {' '.join(f'{k}={v}' for k, v in eos_opts.items())}, "
             f"M/R = {args.compactness:g}, q = {args.mass_ratio:g}, {args.flow}, "
             f"{'x'.join(map(str, res))}")

    bar = None
    if not args.quiet:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(seps), file=sys.stderr, dynamic_ncols=True, unit="conf",
                   desc="qe-sequence")
    rows_so_far: list = []

    last_refresh = [0.0]

    def progress(k, it, residual):
        if bar is None:
            return
        now = time.monotonic()
        bar.set_postfix_str(f"d/M_ch={seps_mch[k]:.4g} it={it} res={residual:.2e}",
                            refresh=now - last_refresh[0] > 1.0)
        if now - last_refresh[0] > 1.0:
            last_refresh[0] = now

    def on_configuration(row, qe):
        rows_so_far.append(row)
        write_csv(rows_so_far, out / "sequence.csv", mch, header, hz)
        if bar is not None:
            bar.update(1)

    try:
        rows = seq.run_sequence(eos, mb, seps, flow=args.flow, field_solver=fs,
                                separation_kind=args.separation_kind, progress=progress,
                                on_configuration=on_configuration,
                                tolerance=args.tolerance, grid=grid,
                                max_iterations=args.max_iterations)
    finally:
        if bar is not None:
            bar.close()
    write_csv(rows, out / "sequence.csv", mch, header, hz)
    figures = [] if args.no_figures else \
        write_figures(rows, out, mch, break_fraction=args.break_fraction, title=title)[0]
    info = sequence_numbers(rows, mch, args.break_fraction)[1]
    meta = {**header, "chirp_mass": mch, "separations_over_Mch": seps_mch,
            "converged": len(rows.converged), "requested": len(seps),
            "stop_reason": rows.stop_reason, "last_chi": rows.last_chi, **info}
    (out / "sequence.json").write_text(json.dumps(meta, indent=2, default=str) + "\n")
    conv = rows.converged
    print(f"qe-sequence: {len(conv)} of {len(seps)} configurations converged "
          f"(M_ch = {mch:.6g}, M_B = {mb[0]:.6g}, {mb[1]:.6g})")
    for r in conv:
        print(f"  d/M_ch = {r['separation'] / mch:8.4f}  Omega M_ch = {r['omega'] * mch:.6f}"
              f"  M_ADM/M_ch = {r['adm_mass'] / mch:.6f}  J/M_ch^2 = "
              f"{r['angular_momentum'] / mch ** 2:.5f}  chi = "
              f"{min(r['star1_chi'], r['star2_chi']):.3f}  ({r['iterations_total']} it, "
              f"{r['wall_time_total']:.1f} s)")
    for key in ("energy", "first_law"):
        fb = info.get(f"{key}_break_frequency_times_Mch")
        if fb is not None:
            note = "" if info[f"{key}_break_frequency_in_range"] else \
                ", outside the sequence: extrapolated"
            print(f"  break frequency from the {key.replace('_', ' ')} fit (dE/df = "
                  f"{args.break_fraction:g} x Newtonian): M_ch f = {fb:.5g} "
                  f"({fb * hz:.4g} Hz for star 1 of {args.ns_mass:g} M_sun{note})")
    if rows.stopped:
        print(f"  stopped at d/M_ch = {rows[-1]['target_separation'] / mch:g}: "
              f"{rows.stop_reason} (last converged chi = {rows.last_chi:.4g})")
    print(f"  wrote {out / 'sequence.csv'}, {out / 'sequence.json'}"
          + "".join(f", {p}" for p in figures))
    if not conv:
        print(f"cfframe qe-sequence: error: the first configuration (d/M_ch = "
              f"{seps_mch[0]:g}) failed: {rows.stop_reason}", file=sys.stderr)
        return EXIT_FIELD_SOLVE
    return EXIT_OK
