"""GW output (issue 19, item 3): l = 2 modes, strain at a distance, gwpy-readable series,
the assembled signal with its parts marked, ``read_gw``, the warnings, the figure's scale.

The physics is checked against independent computations written here: the TT projection
of h_ij = (2/r) Q^[2]_ij with the projector Lambda_ij,kl, the closed-form -2Y_2m of the
LALSuite/SXS convention, the analytic point-mass binary, astropy's constants for G M/c^2
and the megaparsec, and the planar-source inclination law (1 + cos^2 i)/2, cos i.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from test_gw_cli import MCH_MSUN, write_timeseries

from cfframe import gw
from cfframe.cli import gw as gw_cli
from cfframe.cli import main as cfframe_main
from cfframe.units import Units

RNG_SEED = 19


# ----------------------------------------------------------------------------------------
# independent references
# ----------------------------------------------------------------------------------------
def sylm_m2_l2(m, theta, phi):
    """-2Y_2m, the closed forms of LALSuite (XLALSpinWeightedSphericalHarmonic) / SXS."""
    c, s = np.cos(theta), np.sin(theta)
    amp = {2: np.sqrt(5 / (64 * np.pi)) * (1 + c) ** 2,
           1: np.sqrt(5 / (16 * np.pi)) * s * (1 + c),
           0: np.sqrt(15 / (32 * np.pi)) * s ** 2,
           -1: np.sqrt(5 / (16 * np.pi)) * s * (1 - c),
           -2: np.sqrt(5 / (64 * np.pi)) * (1 - c) ** 2}[m]
    return amp * np.exp(1j * m * phi)


def tt_polarizations(q2, theta, phi):
    """h_+, h_x (times r) from h_ij = 2 Q^[2]_ij by the full TT projector."""
    n = np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])
    e_t = np.array([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), -np.sin(theta)])
    e_p = np.array([-np.sin(phi), np.cos(phi), 0.0])
    p = np.eye(3) - np.outer(n, n)
    lam = (np.einsum("ik,jl->ijkl", p, p) - 0.5 * np.einsum("ij,kl->ijkl", p, p))
    h_tt = np.einsum("ijkl,...kl->...ij", lam, 2.0 * q2)
    hp = 0.5 * (np.einsum("i,...ij,j->...", e_t, h_tt, e_t)
                - np.einsum("i,...ij,j->...", e_p, h_tt, e_p))
    hx = 0.5 * (np.einsum("i,...ij,j->...", e_t, h_tt, e_p)
                + np.einsum("i,...ij,j->...", e_p, h_tt, e_t))
    return hp, hx


def random_stf(rng, n):
    a = rng.normal(size=(n, 3, 3))
    a = 0.5 * (a + np.swapaxes(a, 1, 2))
    return a - np.trace(a, axis1=1, axis2=2)[:, None, None] * np.eye(3) / 3.0


DIRECTIONS = [(0.0, 0.0), (0.3, 1.1), (np.pi / 2, 0.4), (2.0, -2.5), (np.pi, 0.7),
              (1e-7, 2.0)]


# ----------------------------------------------------------------------------------------
# the mode decomposition
# ----------------------------------------------------------------------------------------
def test_spin_weighted_harmonics_match_the_closed_forms():
    th = np.linspace(0.0, np.pi, 13)
    for ph in (0.0, 0.7, -2.1):
        for m in range(-2, 3):
            err = np.max(np.abs(gw.spin_weighted_harmonic(-2, 2, m, th, ph)
                                - sylm_m2_l2(m, th, ph)))
            assert err < 1e-15, (m, ph, err)
    # and they are orthonormal on the sphere (Gauss-Legendre x uniform phi: exact here)
    x, w = np.polynomial.legendre.leggauss(12)
    th, ph = np.arccos(x), np.arange(8) * 2 * np.pi / 8
    T, P = np.meshgrid(th, ph, indexing="ij")
    W = np.outer(w, np.full(8, 2 * np.pi / 8))
    ys = [gw.spin_weighted_harmonic(-2, 2, m, T, P) for m in range(-2, 3)]
    gram = np.array([[np.sum(W * a * np.conj(b)) for b in ys] for a in ys])
    assert np.max(np.abs(gram - np.eye(5))) < 1e-14


def test_mode_sum_equals_the_tt_projection_in_every_direction():
    """h_+ - i h_x = sum h_2m -2Y_2m(i, p) for random STF Q^[2], against Lambda_ij,kl h_kl."""
    q2 = random_stf(np.random.default_rng(RNG_SEED), 7)
    modes = gw.quadrupole_modes(q2)
    worst = 0.0
    for th, ph in DIRECTIONS:
        hp_ref, hx_ref = tt_polarizations(q2, th, ph)
        h_sum = sum(modes[(2, m)] * sylm_m2_l2(m, th, ph) for m in range(-2, 3))
        worst = max(worst, np.max(np.abs(h_sum - (hp_ref - 1j * hx_ref))))
        hp, hx = gw.polarizations(q2, th, ph)          # the direct projection used for D
        hp2, hx2 = gw.mode_sum(modes, th, ph)           # cfframe's own sum
        for a, b in ((hp, hp_ref), (hx, hx_ref), (hp2, hp_ref), (hx2, hx_ref)):
            worst = max(worst, np.max(np.abs(a - b)))
    assert worst < 1e-13, worst
    # a real Q: h_2,-m = (-1)^m conj(h_2m); the trace does not enter
    for m in (1, 2):
        assert np.allclose(modes[(2, -m)], (-1) ** m * np.conj(modes[(2, m)]), atol=1e-14)
    shifted = gw.quadrupole_modes(q2 + 3.7 * np.eye(3))
    assert all(np.allclose(shifted[k], modes[k], atol=1e-13) for k in modes)


def test_rotating_quadrupole_modes_and_face_on_strain_agree():
    """Point masses mu at separation r turning at omega: |r h_22| = 8 sqrt(pi/5) mu r^2 w^2,
    h_22 ~ exp(-2 i Phi), the other modes vanish, face-on h_+ - i h_x = h_22 -2Y_22(0)."""
    mu, r, om = 0.3, 7.0, 0.04
    t = np.linspace(0.0, 300.0, 257)
    ph = om * t
    q2 = np.zeros((t.size, 3, 3))      # d^2/dt^2 of mu r^2 (n n - I/3)
    q2[:, 0, 0] = -2 * mu * r ** 2 * om ** 2 * np.cos(2 * ph)
    q2[:, 1, 1] = -q2[:, 0, 0]
    q2[:, 0, 1] = q2[:, 1, 0] = -2 * mu * r ** 2 * om ** 2 * np.sin(2 * ph)
    modes = gw.quadrupole_modes(q2)
    amp = 8 * np.sqrt(np.pi / 5) * mu * r ** 2 * om ** 2
    assert np.allclose(np.abs(modes[(2, 2)]), amp, rtol=1e-14)
    assert np.allclose(modes[(2, 2)], -amp * np.exp(-2j * ph), rtol=1e-13)
    assert all(np.max(np.abs(modes[(2, m)])) < 1e-15 for m in (-1, 0, 1))
    hp, hx = gw.polarizations(q2, 0.0, 0.0)
    assert np.allclose(hp, q2[:, 0, 0] - q2[:, 1, 1]) and np.allclose(hx, 2 * q2[:, 0, 1])
    face_on = modes[(2, 2)] * sylm_m2_l2(2, 0.0, 0.0)
    assert np.max(np.abs(face_on - (hp - 1j * hx))) < 1e-15
    assert np.max(np.abs(np.hypot(hp, hx) - 4 * mu * r ** 2 * om ** 2)) < 1e-14


def test_strain_per_code_length_is_gm_over_c2_d():
    from astropy import constants as const
    from astropy import units as u

    for m_u, d in ((1.0, 100.0), (1.21877, 40.0), (2.8, 1e3)):
        ref = float((const.G * m_u * const.M_sun / const.c ** 2 / (d * u.Mpc)).decompose())
        got = gw.strain_per_code_length(Units(m_u), d)
        assert got == pytest.approx(ref, rel=1e-8), (m_u, d, got, ref)
    assert gw.MPC_M == pytest.approx((1 * u.Mpc).to_value(u.m), rel=1e-15)
    assert gw.total_mass_for(1.0, 1.0) == pytest.approx(2 ** 1.2, rel=1e-15)
    assert gw.total_mass_for(gw.chirp_mass_msun_for_equal_stars(1.4), 1.0) == \
        pytest.approx(2.8, rel=1e-14)


# ----------------------------------------------------------------------------------------
# cfframe gw: the files
# ----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def qe_run(tmp_path_factory):
    """The quasi-equilibrium inspiral of test_gw_cli (the paper's relations), M_ch = 1."""
    rng = np.random.default_rng(18)
    t = np.concatenate([[0.0], np.cumsum(0.5 + 0.3 * rng.random(2200))])
    t = t[t < 1480.0]
    qd, f = gw.quasi_equilibrium_signal(gw.paper_relations(1.0), t, f_initial=0.004)
    run_dir = tmp_path_factory.mktemp("runs") / "qe"
    write_timeseries(run_dir, t, qd, omega=np.pi * f)
    return run_dir, t, qd


def test_gw_writes_gwpy_readable_strain_modes_and_marked_signal(qe_run, capsys):
    from astropy import constants as const
    from astropy import units as u
    from gwpy.timeseries import TimeSeries

    run_dir, t, qd = qe_run
    incl, azim, dist, gps = 30.0, 20.0, 50.0, 1.0e9
    assert cfframe_main(["gw", str(run_dir), "--distance", str(dist), "--inclination",
                         str(incl), "--azimuth", str(azim), "--gps-start", str(gps),
                         "--json", "--no-figures"]) == 0
    cap = capsys.readouterr()
    head = json.loads(cap.out)                       # stdout: the JSON object alone
    assert "inspiral (paper) matched" in cap.err     # the report went to stderr
    assert head["warnings"] == [] and head["parseval_ok"] and head["radiating"]
    assert abs(head["parseval_relative_difference"]) < 1e-6
    path = run_dir / "gw.h5"
    units = Units(MCH_MSUN)
    with h5py.File(path, "r") as h5:
        st, sig, calc = h5["strain"], h5["signal"], h5["calculated"]
        dt_code = h5.attrs["sample_step"]
        t_sig, part = sig["t"][()], sig["part"][()]
        hp_face, hx_face = sig["h_plus"][()], sig["h_cross"][()]
        t_calc, hpc_face, hxc_face = calc["t"][()], calc["h_plus"][()], calc["h_cross"][()]
        assert json.loads(h5.attrs["warnings"]) == []
        mg = h5["modes"]
        assert mg.attrs["total_mass"] == pytest.approx(2 ** 1.2) and mg.attrs["mass_ratio"] == 1
        assert mg.attrs["total_mass_msun"] == pytest.approx(2.8, rel=1e-6)
        assert sorted(mg) == sorted(f"Y_l2_m{m}.dat" for m in range(-2, 3))
        h22 = mg["Y_l2_m2.dat"][()]
        assert set(st) == {"h_plus", "h_cross", "calculated_h_plus", "calculated_h_cross"}
        for name in st:   # nothing else: gwpy passes every attribute to TimeSeries()
            assert set(st[name].attrs) == {"unit", "t0", "dt", "name", "channel"}

    # the parts: precursor before the matching time, the run up to its end, then the tail
    assert set(np.unique(part)) == {0, 1, 2}
    assert np.all((part == 1) == ((t_sig >= 250.0) & (t_sig <= t[-1])))
    assert np.all(part[t_sig < 250.0] == 0) and np.all(part[t_sig > t[-1]] == 2)
    # the calculated signal on the same uniform grid, every sample of the run, no taper
    assert np.allclose(np.diff(t_calc), dt_code, rtol=1e-9)
    assert t_calc[0] >= t[0] and t_calc[-1] <= t[-1] and t[-1] - t_calc[-1] < dt_code
    steps = (t_calc - t_sig[0]) / dt_code
    assert np.allclose(steps, np.round(steps), atol=1e-6)     # the grid of signal/
    st_run = gw.strain(t, qd)
    ref = np.interp(t_calc, t, st_run.h_plus)
    amp = np.max(np.abs(st_run.h_plus))
    assert np.max(np.abs(hpc_face - ref)) < 2e-3 * amp
    shared = (t_sig >= 250.0 + 1e-9) & (t_sig <= t[-1])
    k = np.searchsorted(t_calc, t_sig[shared])
    assert np.allclose(hp_face[shared], hpc_face[k], atol=1e-12 * amp)

    # gwpy: t0, dt in seconds, strain unit; values = (1+cos^2 i)/2, cos i law x G M/c^2/D
    ts = TimeSeries.read(path, path="strain/h_plus")
    tx = TimeSeries.read(path, path="strain/h_cross")
    assert ts.unit == u.Unit("strain") and str(ts.unit) == "strain"
    assert ts.dt.to_value(u.s) == pytest.approx(dt_code * units.time_s, rel=1e-12)
    assert ts.t0.to_value(u.s) == pytest.approx(gps + t_sig[0] * units.time_s, rel=1e-12)
    assert ts.size == t_sig.size
    scale = float((const.G * MCH_MSUN * const.M_sun / const.c ** 2 / (dist * u.Mpc))
                  .decompose())
    i, p = math.radians(incl), math.radians(azim)
    hp_ref = 0.5 * (1 + math.cos(i) ** 2) * (hp_face * math.cos(2 * p) + hx_face * math.sin(2 * p))
    hx_ref = math.cos(i) * (-hp_face * math.sin(2 * p) + hx_face * math.cos(2 * p))
    peak = np.max(np.abs(hp_face)) * scale
    assert np.max(np.abs(ts.value - hp_ref * scale)) < 1e-9 * peak
    assert np.max(np.abs(tx.value - hx_ref * scale)) < 1e-9 * peak
    assert 1e-23 < peak < 1e-21                       # two 1.4 M_sun stars at 50 Mpc
    tc = TimeSeries.read(path, path="strain/calculated_h_plus")
    assert tc.t0.to_value(u.s) == pytest.approx(gps + t_calc[0] * units.time_s, rel=1e-12)

    # read_gw: the same numbers, the modes (SXS: t/M, Re, Im of r h/M)
    data = gw.read_gw(run_dir)
    assert data.warnings == []
    assert np.array_equal(data.timeseries("h_plus").value, ts.value)
    mt = 2 ** 1.2
    assert np.allclose(h22[:, 0], t_calc / mt) and np.allclose(data.modes_t, t_calc / mt)
    assert np.allclose(data.modes[(2, 2)], h22[:, 1] + 1j * h22[:, 2])
    # face-on: |h_22| -2Y_22(0) = |h_+ - i h_x|, and the mode sum at (i, p) is strain/ / scale
    face = np.abs(data.modes[(2, 2)]) * np.abs(sylm_m2_l2(2, 0.0, 0.0))
    assert np.allclose(face, np.hypot(hpc_face, hxc_face) / mt, rtol=1e-10)
    hps, hxs = gw.mode_sum({k: v * mt for k, v in data.modes.items()}, i, p)
    assert np.max(np.abs(hps * scale - data.strain["calculated_h_plus"][2])) < 1e-9 * peak
    assert np.max(np.abs(hxs * scale - data.strain["calculated_h_cross"][2])) < 1e-9 * peak
    assert head["peak_mode_amplitude"]["2,2"] == pytest.approx(np.max(np.abs(h22[:, 1] + 1j
                                                                             * h22[:, 2])))
    assert np.allclose(data.f_hz, data.f * units.frequency_hz)


def test_gw_warns_when_nothing_radiates_and_when_parseval_fails(tmp_path, capsys):
    # a spherical star: Q = 0 throughout
    still = tmp_path / "still"
    write_timeseries(still, np.linspace(0.0, 100.0, 200), np.zeros((200, 3, 3)))
    assert cfframe_main(["gw", str(still), "--no-figures"]) == 0
    err = capsys.readouterr().err
    assert "cfframe gw: warning: no radiating quadrupole" in err
    data = gw.read_gw(still)
    assert len(data.warnings) == 1 and data.warnings[0].startswith("no radiating quadrupole")
    assert not data.attrs["radiating"]

    # a circular binary on a uniform grid with 6 points per GW cycle: Parseval fails (6 %)
    t = np.linspace(0.0, 600.0, 3001)
    om, mu, r = 0.05, 0.25, 5.0
    n = np.stack([np.cos(om * t), np.sin(om * t), 0 * t], -1)
    m = np.stack([-np.sin(om * t), np.cos(om * t), 0 * t], -1)
    qd = mu * r ** 2 * om * (np.einsum("ti,tj->tij", n, m) + np.einsum("ti,tj->tij", m, n))
    circ = tmp_path / "circ"
    write_timeseries(circ, t, qd)
    assert cfframe_main(["gw", str(circ), "--inspiral", "none", "--no-figures",
                         "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["warnings"] == [] and "warning" not in cap.err
    assert cfframe_main(["gw", str(circ), "--inspiral", "none", "--no-figures", "--json",
                         "--sample-step", "10"]) == 0
    cap = capsys.readouterr()
    head = json.loads(cap.out)
    assert "cfframe gw: warning: Parseval check failed" in cap.err
    assert not head["parseval_ok"] and abs(head["parseval_relative_difference"]) > 0.03
    data = gw.read_gw(circ)
    assert any(w.startswith("Parseval check failed") for w in data.warnings)
    assert data.attrs["parseval_relative_difference"] == pytest.approx(
        head["parseval_relative_difference"])


def test_spectrum_figure_scales_to_the_data_and_its_hz_axis_is_f_hz(qe_run, tmp_path,
                                                                    monkeypatch, capsys):
    run_dir, t, qd = qe_run
    weak = tmp_path / "weak"
    write_timeseries(weak, t, 1e-6 * qd)
    figs = []
    real = gw_cli.spectrum_figure

    def keep(*a, **k):
        fig = real(*a, **k)
        figs.append(fig)
        return fig

    monkeypatch.setattr(gw_cli, "spectrum_figure", keep)
    assert cfframe_main(["gw", str(weak), "--ns-mass", "1.35"]) == 0
    capsys.readouterr()
    (fig,) = figs
    ax = fig.axes[0]
    data_lines = [ln for ln in ax.get_lines() if ln.get_label().startswith(
        ("this run", "calculated signal", "inspiral precursor"))]
    assert len(data_lines) >= 2
    y = np.concatenate([ln.get_ydata() for ln in data_lines])
    y = y[np.isfinite(y) & (y > 0)]
    lo, hi = ax.get_ylim()
    # the data's scale (at most six decades), not the reference laws' (10^12 higher here)
    assert y.max() <= hi <= 10 * y.max() and hi / lo <= 1e6 * (1 + 1e-9)
    assert np.mean(y >= lo) > 0.5
    newt = [ln for ln in ax.get_lines() if ln.get_label().startswith("Newtonian")][0]
    assert np.min(newt.get_ydata()) > 1e6 * hi
    # the upper axis: the same Hz as f_Hz, from the same mass (two 1.35 M_sun stars)
    (sec,) = ax.child_axes
    hz_axis = sec.get_xlim()[0] / ax.get_xlim()[0]
    with h5py.File(weak / "gw.h5", "r") as h5:
        f, f_hz = h5["f"][1:], h5["f_Hz"][1:]
        assert h5.attrs["UnitMass_in_Msun"] == pytest.approx(1.35 * 2 ** -0.2)
    chirp = 1.0
    assert hz_axis == pytest.approx(np.median(f_hz / f) / chirp, rel=1e-12)
    assert hz_axis == pytest.approx(gw.hz_per_inverse_chirp_mass(1.35), rel=1e-12)
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_read_gw_of_a_file_without_observer_or_modes(tmp_path):
    """write_gw without an observer or masses (the former layout plus calculated/, signal/
    part) reads back with strain and modes None."""
    t = np.linspace(0.0, 600.0, 601)
    om, mu, r = 0.05, 0.25, 5.0
    n = np.stack([np.cos(om * t), np.sin(om * t), 0 * t], -1)
    m = np.stack([-np.sin(om * t), np.cos(om * t), 0 * t], -1)
    qd = mu * r ** 2 * om * (np.einsum("ti,tj->tij", n, m) + np.einsum("ti,tj->tij", m, n))
    res = gw.gw_spectrum(t, qd)
    gw.write_gw(tmp_path / "gw.h5", res, Units(1.0))
    data = gw.read_gw(tmp_path / "gw.h5")
    assert data.strain is None and data.modes is None and data.warnings == []
    assert np.array_equal(data.signal["part"], res.signal_part)
    assert set(np.unique(res.signal_part)) == {1, 2}       # no precursor: run, ringdown
    with pytest.raises(KeyError, match="no strain/h_plus"):
        data.timeseries("h_plus")
    with pytest.raises(FileNotFoundError):
        gw.read_gw(tmp_path / "nothing")
