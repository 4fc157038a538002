"""Host-side analysis (warp_vortex.analysis) against hand-made trajectories with known answers.

The synthetic trajectories are built here from closed-form angles
``phi_i(tau)`` and radii ``r_i(tau)``; every expected value (frequencies,
Fourier coefficients, periods, passing counts, transition times) is written
down from those formulas, never taken from the code under test.
"""

import math

import numpy as np
import pytest

import warp_vortex as wv
import warp_vortex.analysis as an

R = 10.0
OMEGA = 1.0213  # mean orbital frequency of the synthetic signals, units Omega_1
W = 0.3         # frequency of the relative motion, units Omega_1
STEP = 0.05     # frame spacing in tau


def make_traj(t, phi, r=None, status=None):
    """A Trajectory of E ensembles from angles phi (T, E, N) and radii r (T, E, N) (default R)."""
    phi = np.asarray(phi, dtype=np.float64)
    r = np.full_like(phi, R) if r is None else np.asarray(r, dtype=np.float64)
    pos = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(phi)], axis=-1)
    e, n = phi.shape[1], phi.shape[2]
    status = np.zeros(e, np.int32) if status is None else np.asarray(status, np.int32)
    return wv.Trajectory(scene=wv.Scene(n, R, 10.0), t=np.asarray(t, dtype=np.float64), positions=pos,
                         status=status, fail_time=np.where(status != 0, 0.0, np.nan),
                         min_distance=np.full(e, 3.0), dt=STEP, integrator="synthetic", provenance={})


def grid(periods, w=W, step=STEP, t0=0.0):
    return t0 + np.arange(int(round(periods * 2 * np.pi / w / step))) * step


def g(theta, a1=0.1, p=0.7, a2=0.03, a3=0.02):
    """Relative motion with harmonics: A1 sin(th + p) + A2 sin(2 th) + A3 cos(3 th)."""
    return a1 * np.sin(theta + p) + a2 * np.sin(2 * theta) + a3 * np.cos(3 * theta)


def drafting(t, n=3, omega=OMEGA, w=W, noise=0.0, seed=0, radial=0.01, **kw):
    """Travelling-wave pattern: phi_i = Omega tau + 2 pi i/n + g(w tau - 2 pi i/n), r_i = R (1 + radial cos(...)).

    Sphere i repeats sphere 0's motion a time (2 pi i / n) / w later, as in the
    three-sphere drafting cycle; sphere 0's relative signal is exactly g(w tau).
    """
    shift = 2 * np.pi * np.arange(n) / n
    th = w * t[:, None] - shift[None, :]
    phi = omega * t[:, None] + shift[None, :] + g(th, **kw)
    phi = phi + noise * np.random.default_rng(seed).standard_normal(phi.shape)
    r = R * (1 + radial * np.cos(th + 0.4))
    return phi[:, None, :], r[:, None, :]


def rotation(t, n=3, omega=OMEGA, phase=0.3):
    phi = omega * t[:, None] + phase + 2 * np.pi * np.arange(n)[None, :] / n
    return phi[:, None, :], np.full((t.size, 1, n), R)


def passing3(t, d=0.15, eps=0.15, w=W):
    """Spheres 0 and 1 swap places twice per period 2 pi / w (at cos(w tau) = 0); sphere 2 is opposite."""
    c, s = np.cos(w * t), np.sin(w * t)
    psi = np.stack([d * c, -d * c, np.full_like(t, np.pi)], -1)
    r = R * np.stack([1 + eps * s, 1 - eps * s, np.ones_like(t)], -1)
    return (OMEGA * t[:, None] + psi)[:, None, :], r[:, None, :]


def irregular(t, w=W):
    """Quasi-periodic relative motion: spheres 0 and 1 oscillate at w and sqrt(2) w, never returning."""
    u = 0.1 * np.sin(w * t)
    v = 0.1 * np.sin(np.sqrt(2) * w * t + 0.3)
    psi = np.stack([u, 2 * np.pi / 3 + v, 4 * np.pi / 3 - u - v], -1)
    r = R * np.stack([1 + 0.5 * v, 1 - 0.5 * u, np.ones_like(t)], -1)
    return (OMEGA * t[:, None] + psi)[:, None, :], r[:, None, :]


def lapping(t, w=W):
    """Sphere 0 gains one turn on the others per period 2 pi / w; the mean angle advances at Omega + w/3."""
    wt = w * t
    phi = OMEGA * t[:, None] + np.stack([wt + 0.1 * np.sin(wt), 2 * np.pi / 3 + 0.05 * np.sin(wt),
                                         4 * np.pi / 3 - 0.05 * np.sin(wt + 0.5)], -1)
    r = R * np.stack([1 + 0.2 * np.cos(wt), 1 - 0.02 * np.cos(wt), 1 + 0.03 * np.sin(wt)], -1)
    return phi[:, None], r[:, None]


def four_chain(t, ts, swap="worm", d=0.4, eps=0.15):
    """Four spheres in a chain; over each shape cycle ts two of them exchange places.

    ``swap="worm"``: spheres A (lead, psi = d) and C (third, psi = -d) exchange
    (A drifts back outside, C moves up inside), B (psi = 0.3 d) and D (-2 d) stay:
    3 passings per ts, the first and third exchanged (the paper's worm, Fig. 8 worm-dynamics).
    ``swap="adjacent"``: B and C (second and third) exchange; 1 passing per ts.
    """
    x = np.pi * t / ts
    c, s = np.cos(x), np.sin(x)
    one = np.ones_like(t)
    if swap == "worm":
        psi = np.stack([d * c, 0.3 * d * one, -d * c, -2 * d * one], -1)
        rr = np.stack([1 + eps * s, one, 1 - eps * s, one], -1)
    else:
        psi = np.stack([d * one, 0.3 * d * c, -0.3 * d * c, -2 * d * one], -1)
        rr = np.stack([one, 1 + eps * s, 1 - eps * s, one], -1)
    return (OMEGA * t[:, None] + psi)[:, None, :], (R * rr)[:, None, :]


def count_roots(c, x_end):
    """Number of x in (0, x_end] with cos x = c, enumerated from x = +-arccos(c) + 2 pi k."""
    a = math.acos(c)
    ks = range(-1, int(x_end / (2 * np.pi)) + 2)
    roots = {round(s * a + 2 * np.pi * k, 12) for k in ks for s in (1, -1)}
    return sum(1 for x in roots if 0 < x <= x_end)


def stack(*parts):
    """Concatenate (T, 1, N) parts along the ensemble axis."""
    return np.concatenate([p[0] for p in parts], axis=1), np.concatenate([p[1] for p in parts], axis=1)


# --------------------------------------------------------------------------- angles and frequencies

def test_angle_is_continuous_and_matches_the_closed_form_up_to_whole_turns():
    """angle() equals the generating phi_i(tau) plus a constant whole number of turns (to 1e-9 rad),
    and angular_velocity() equals d/dtau of the mean angle within the central-difference error
    step^2 |Phi'''| / 6 (here < 2e-6) over 40 turns of the ring."""
    t = grid(6, step=0.02)
    phi, r = drafting(t, omega=OMEGA)
    traj = make_traj(t, phi, r)
    got = an.angle(traj)
    turns = (got - phi) / (2 * np.pi)
    assert np.abs(turns - np.round(turns)).max() < 1e-9
    assert np.ptp(np.round(turns), axis=0).max() == 0
    # exact derivative of the mean angle: Omega + d/dtau mean_i g(w tau - 2 pi i/3) = Omega - 3 w A3 sin(3 w tau)
    want = OMEGA - 3 * W * 0.02 * np.sin(3 * W * t)
    err = an.angular_velocity(traj)[:, 0] - want
    assert np.abs(err).max() < 2e-6


def test_angle_keeps_a_cluster_across_the_branch_cut_contiguous():
    """Three spheres at pi - 0.1, pi + 0.05, pi + 0.2 straddle arctan2's branch at +-pi: angle() puts
    them within 0.3 rad of each other (not 2 pi apart), in the order they have along the ring."""
    t = np.arange(10) * STEP
    phi0 = np.pi + np.array([-0.1, 0.05, 0.2])
    phi = (phi0[None, :] + OMEGA * t[:, None])[:, None, :]
    got = an.angle(make_traj(t, phi))[:, 0]
    np.testing.assert_allclose(got - got[:, :1], np.broadcast_to([0.0, 0.15, 0.3], got.shape), atol=1e-12)


def test_angles_are_the_same_whatever_block_of_frames_they_are_unwrapped_in(monkeypatch):
    """angle() and radial_displacement() go through a run in blocks of an.frames.BLOCK_ELEMENTS: with blocks of
    1 frame, 7 frames and the whole run the results agree bit for bit (so an ensemble's numbers do not
    depend on the batch, whose size sets the blocks); the angles are the generating ones (random turns of
    up to 3 rad per frame, forwards and backwards) plus a constant whole number of turns (1e-9 rad), and
    the radii are the generating ones (1e-12)."""
    rng = np.random.default_rng(3)
    t = np.arange(400) * STEP
    phi = np.cumsum(np.clip(rng.normal(0.3, 1.2, (t.size, 5, 3)), -3.0, 3.0), axis=0)
    r = R * (1.0 + 0.1 * rng.standard_normal(phi.shape))
    traj = make_traj(t, phi, r)
    got = {}
    for block in (1, 7 * 15, 10**9):
        monkeypatch.setattr(an.frames, "BLOCK_ELEMENTS", block)
        got[block] = an.angle(traj), an.radial_displacement(traj)
    for block in (1, 7 * 15):
        np.testing.assert_array_equal(got[block][0], got[10**9][0])
        np.testing.assert_array_equal(got[block][1], got[10**9][1])
    turns = (got[1][0] - phi) / (2 * np.pi)
    assert np.abs(turns - np.round(turns)).max() < 1e-9 / (2 * np.pi)
    assert np.ptp(np.round(turns), axis=0).max() == 0
    np.testing.assert_allclose(got[1][1], r / R - 1.0, rtol=0, atol=1e-12)


def test_rigid_rotation_mean_frequency_is_exact_and_cycle_is_regular():
    """A rigid rotation at Omega: mean_frequency = Omega to 1e-12 over 50 turns, with or without a
    window; limit_cycle calls it regular with the same frequency; cycle_type says 'regular'."""
    t = grid(10)
    traj = make_traj(t, *rotation(t, omega=0.978108802))
    assert abs(an.mean_frequency(traj)[0] - 0.978108802) < 1e-12
    assert abs(an.mean_frequency(traj, start=37.0, stop=150.0)[0] - 0.978108802) < 1e-12
    lc = an.limit_cycle(traj, omega_n=0.978108802)
    assert lc.regular[0] and not lc.periodic[0]
    assert abs(lc.mean_frequency[0] - 0.978108802) < 1e-12
    assert np.isnan(lc.transition_time[0])
    assert an.cycle_type(traj)[0] == "regular"
    assert an.passings(traj)[0] == 0


def test_mean_frequency_of_an_oscillating_cluster():
    """Drafting pattern with noise 1e-4 rad over 20.4 periods (L ~ 427): the least-squares slope of the
    mean angle recovers Omega to 2e-6 (bias bound 12 A3 / (3 w L^2) = 1.5e-6 from the 3rd harmonic
    that survives in the mean, plus noise ~1e-8).  When sphere 0 laps the others (its own slope is
    Omega + w), the mean frequency is that of the mean angle, Omega + w/3, to 2e-5 (bias bound
    12 x 0.04 / (w L^2) = 1.4e-5 from the mean angle's oscillation of amplitude < 0.04 over L = 343)."""
    t = grid(20.37)
    traj = make_traj(t, *drafting(t, noise=1e-4))
    assert abs(an.mean_frequency(traj)[0] - OMEGA) < 2e-6
    t = grid(16.4)
    assert abs(an.mean_frequency(make_traj(t, *lapping(t)))[0] - (OMEGA + W / 3)) < 2e-5


# --------------------------------------------------------------------------- spectrum

def test_spectrum_coefficients_on_bins():
    """A window of exactly 20 periods puts w, 2w, 3w on bins 20, 40, 60 (resolution 2 pi / L = w / 20).
    With the Hann taper and its coherent-gain correction the cos/sin coefficients, referred to tau = 0,
    are A1 sin p, A1 cos p (h = 1), 0, A2 (h = 2), A3, 0 (h = 3) to 2e-5 rad (noise 1e-4 contributes
    ~2e-6, the leaked detrending ramp ~1e-6); bins 5 or more away from the harmonics are below 2e-5.
    Zero padding by 4 gives the same values at bins 4k to 1e-12.  The boxcar with the exact
    omega_mean removed gives the same coefficients to 1e-5."""
    m = 8000
    step = 20 * 2 * np.pi / W / m
    t = 13.0 + np.arange(m) * step  # the window starts at tau = 13: phases must still refer to tau = 0
    phi, r = drafting(t, noise=1e-4)
    traj = make_traj(t, phi, r)
    omega, a, b = an.spectrum(traj)
    np.testing.assert_allclose(omega[:4], 2 * np.pi * np.arange(4) / (m * step), rtol=1e-12)
    dw = 2 * np.pi / (m * step)
    k = np.rint(np.array([1, 2, 3]) * W / dw).astype(int)
    assert list(k) == [20, 40, 60]
    want_a = [0.1 * np.sin(0.7), 0.0, 0.02]
    want_b = [0.1 * np.cos(0.7), 0.03, 0.0]
    np.testing.assert_allclose(a[k, 0], want_a, atol=2e-5)
    np.testing.assert_allclose(b[k, 0], want_b, atol=2e-5)
    far = np.ones(omega.size, bool)
    far[:5] = False
    for kk in k:
        far[kk - 4:kk + 5] = False
    assert np.hypot(a[far, 0], b[far, 0]).max() < 2e-5

    om4, a4, b4 = an.spectrum(traj, pad=4)
    np.testing.assert_allclose(om4[::4][:omega.size], omega, rtol=1e-12)
    np.testing.assert_allclose(a4[::4][:omega.size], a, atol=1e-12)
    np.testing.assert_allclose(b4[::4][:omega.size], b, atol=1e-12)

    _, ab, bb = an.spectrum(traj, window=None, omega_mean=OMEGA)
    np.testing.assert_allclose(ab[k, 0], want_a, atol=1e-5)
    np.testing.assert_allclose(bb[k, 0], want_b, atol=1e-5)


# --------------------------------------------------------------------------- characteristic frequency

@pytest.mark.parametrize("noise, tol_w, tol_c, tol_r", [(1e-4, 1e-6, 1e-5, 1e-4), (1e-6, 1e-8, 1e-7, 1e-6)])
def test_characteristic_frequency_and_harmonics_off_bin(noise, tol_w, tol_c, tol_r):
    """Window of 20.37 periods (w between bins), 8500 frames, white noise 1e-4 (1e-6) rad:
    omega* = w to 1e-6 (1e-8) relative (Cramer-Rao ~3e-7 x noise/1e-4; the FFT-peak guess alone is
    off by ~1.6e-6); the fitted cos/sin coefficients of harmonics 1..3 referred to tau = 0 to 1e-5
    (1e-7) rad and harmonics 4, 5 below that; harmonic ratios A2/A1 = 0.3, A3/A1 = 0.2 to 1e-4 (1e-6);
    the fitted trend is Omega to 1e-6 and the residual rms is the noise to 5 %."""
    t = grid(20.37, t0=5.0)
    traj = make_traj(t, *drafting(t, noise=noise))
    fit = an.fit_harmonics(traj)
    assert abs(fit.omega[0] / W - 1) < tol_w
    assert fit.converged[0]
    np.testing.assert_allclose(fit.a[:3, 0], [0.1 * np.sin(0.7), 0.0, 0.02], atol=tol_c)
    np.testing.assert_allclose(fit.b[:3, 0], [0.1 * np.cos(0.7), 0.03, 0.0], atol=tol_c)
    assert np.abs(fit.amplitude[3:, 0]).max() < tol_c
    assert abs(fit.slope[0] - OMEGA) < 1e-6
    assert abs(fit.rms[0] / noise - 1) < 0.05
    assert abs(an.characteristic_frequency(traj)[0] / W - 1) < tol_w
    np.testing.assert_allclose(an.harmonic_ratios(traj)[0], [0.3, 0.2], atol=tol_r)
    # every sphere of the travelling wave has the same fundamental
    assert abs(an.characteristic_frequency(traj, particle=2)[0] / W - 1) < tol_w


@pytest.mark.parametrize("a1", [0.02, 0.0])
def test_fundamental_is_not_the_strongest_peak(a1):
    """Second harmonic 5x (or infinitely) stronger than the fundamental, third 3x: the strongest
    spectral peak is at 2w (checked from the spectrum), yet omega* = w to 1e-5 relative (window 20.37
    periods, noise 1e-5).  With a weak fundamental its ratios are A2/A1 = 5, A3/A1 = 3 to 1e-2."""
    t = grid(20.37)
    traj = make_traj(t, *drafting(t, noise=1e-5, a1=a1, a2=0.1, a3=0.06))
    omega, a, b = an.spectrum(traj)
    strongest = omega[np.argmax(np.hypot(a[:, 0], b[:, 0])[3:]) + 3]
    assert abs(strongest / (2 * W) - 1) < 0.05
    assert abs(an.characteristic_frequency(traj)[0] / W - 1) < 1e-5
    if a1 > 0:
        np.testing.assert_allclose(an.harmonic_ratios(traj)[0], [5.0, 3.0], atol=1e-2)


def test_no_relative_motion_gives_no_characteristic_frequency():
    """A rigid rotation has no fundamental: NaN (not a frequency picked from rounding noise)."""
    t = grid(20)
    traj = make_traj(t, *rotation(t))
    assert np.isnan(an.characteristic_frequency(traj)[0])


# --------------------------------------------------------------------------- limit cycles

def test_limit_cycle_of_a_drafting_pattern():
    """Travelling wave, noise 1e-5 rad, 30 periods: periodic with period 2 pi / w to 1e-5 relative
    (lag 1, all 29 returns matched), mean frequency Omega to 1e-6 (whole periods), velocity range
    Omega -+ 3 w A3 (the exact range of dPhi/dtau) to 1e-3; cycle type 'drafting', no passings;
    2 pi / period agrees with characteristic_frequency to 1e-5."""
    t = grid(30)
    traj = make_traj(t, *drafting(t, noise=1e-5))
    lc = an.limit_cycle(traj, omega_n=0.978)
    assert lc.periodic[0] and not lc.regular[0]
    assert abs(lc.period[0] / (2 * np.pi / W) - 1) < 1e-5
    assert lc.lag[0] == 1 and lc.returns[0] >= 28
    assert lc.mismatch[0] < lc.tolerance
    assert abs(lc.mean_frequency[0] - OMEGA) < 1e-6
    np.testing.assert_allclose(lc.velocity_range[0], [OMEGA - 3 * W * 0.02, OMEGA + 3 * W * 0.02], atol=1e-3)
    assert lc.sphere_velocity_range[0, 0] < lc.velocity_range[0, 0] < lc.velocity_range[0, 1] \
        < lc.sphere_velocity_range[0, 1]
    assert an.passings(traj)[0] == 0
    assert an.cycle_type(traj)[0] == "drafting"
    assert abs(2 * np.pi / lc.period[0] / an.characteristic_frequency(traj)[0] - 1) < 1e-5


def test_limit_cycle_with_two_section_crossings_per_period():
    """A strong 2nd harmonic (A2 = 0.09 > A1 / 2) makes the section coordinate cross its mean twice per
    period: the lag is 2 and the period still 2 pi / w to 1e-6 relative (no noise)."""
    t = grid(25)
    traj = make_traj(t, *drafting(t, a1=0.1, p=0.0, a2=0.09, a3=0.0, radial=0.0))
    lc = an.limit_cycle(traj, omega_n=1.0)
    assert lc.periodic[0] and lc.lag[0] == 2
    assert abs(lc.period[0] / (2 * np.pi / W) - 1) < 1e-6


def test_transition_time_of_a_ramp_from_omega_n(monkeypatch):
    """Mean angular velocity Omega_N + dOmega (1 + tanh((tau - tau_c)/5)) / 2 with a relative motion
    growing with the same envelope: the centred one-period mean passes halfway exactly at tau_c = 100
    by symmetry (found to 1e-3); the cycle (after the transient) has mean frequency Omega_N + dOmega
    to 1e-9 and starts after tau_c.  Omega_N is left for limit_cycle to evaluate for the trajectory's
    scene (N = 3, R = 10, K = 10, RPY).  The sliding mean taken in blocks of 7 frames gives the same
    time bit for bit."""
    t = grid(60)
    tau_c, width, om_n, d_om = 100.0, 5.0, wv.regular_frequency(wv.Scene(3, R, 10.0)), 0.05
    x = (t - tau_c) / width
    log_cosh = np.logaddexp(x, -x) - np.log(2.0)
    big_phi = om_n * t + d_om * (t / 2 + width / 2 * log_cosh)
    env = 0.5 * (1 + np.tanh(x))
    shift = 2 * np.pi * np.arange(3) / 3
    th = W * t[:, None] - shift
    psi = env[:, None] * g(th, a3=0.0)      # sums to zero over the three spheres
    phi = (big_phi[:, None] + shift + psi)[:, None, :]
    r = (R * (1 + 0.01 * env[:, None] * np.cos(th)))[:, None, :]
    traj = make_traj(t, phi, r)
    lc = an.limit_cycle(traj)
    assert lc.omega_n == om_n
    assert lc.periodic[0]
    assert abs(lc.mean_frequency[0] - (om_n + d_om)) < 1e-9
    assert lc.onset[0] > tau_c
    assert abs(lc.transition_time[0] - tau_c) < 1e-3
    monkeypatch.setattr(an.frames, "BLOCK_ELEMENTS", 7)  # the sliding mean in blocks of 7 frames: the same crossing
    assert an.limit_cycle(traj).transition_time[0] == lc.transition_time[0]


def test_irregular_motion_is_not_periodic():
    """Quasi-periodic relative motion (w and sqrt(2) w, amplitude 0.1): no lag up to 24 section
    crossings returns within 1e-3, so not periodic, NaN period, and cycle type 'irregular'."""
    t = grid(30)
    traj = make_traj(t, *irregular(t))
    lc = an.limit_cycle(traj, omega_n=1.0)
    assert not lc.periodic[0] and not lc.regular[0] and np.isnan(lc.period[0])
    assert an.cycle_type(traj)[0] == "irregular"


def test_limit_cycle_modulo_laps():
    """Sphere 0 laps the other two once per period 2 pi / w (phi_0 - Omega tau = w tau + 0.1 sin(w tau)):
    the relative angles drift, but the state returns modulo a whole turn, so the cycle is periodic
    with period 2 pi / w (1e-6) and mean frequency Omega + w/3 (1e-8: whole periods, up to the
    interpolation of Phi at the two ends, step^2 |Phi''| / (4 span) ~ 3e-9); it is a
    'passing' cycle with as many passings as the closed-form pair differences cross multiples of 2 pi."""
    t = grid(16.4)
    wt = W * t
    traj = make_traj(t, *lapping(t))
    lc = an.limit_cycle(traj, omega_n=1.0)
    assert lc.periodic[0]
    assert abs(lc.period[0] / (2 * np.pi / W) - 1) < 1e-6
    assert abs(lc.mean_frequency[0] - (OMEGA + W / 3)) < 1e-8
    # phi_0 - phi_1 and phi_0 - phi_2 increase monotonically; phi_1 - phi_2 stays in (-2.3, -1.9)
    f01 = lambda x: x + 0.05 * np.sin(x) - 2 * np.pi / 3
    f02 = lambda x: x + 0.1 * np.sin(x) + 0.05 * np.sin(x + 0.5) - 4 * np.pi / 3
    want = sum(int(np.floor(f(wt[-1]) / (2 * np.pi)) - np.floor(f(wt[0]) / (2 * np.pi))) for f in (f01, f02))
    assert want >= 30
    assert an.passings(traj)[0] == want
    assert an.cycle_type(traj)[0] == "passing"


# --------------------------------------------------------------------------- order changes

def test_passings_of_two_spheres_swapping_places():
    """Spheres 0 and 1 at psi = +-d cos(w tau) swap order at each zero of cos(w tau): the count over
    [0, tau_end] and over a sub-window equals the number of zeros (enumerated from pi/2 + k pi);
    the cycle is periodic with period 2 pi / w (1e-6) and of type 'passing'."""
    t = grid(12.3)
    traj = make_traj(t, *passing3(t))
    zeros = count_roots(0.0, W * t[-1])
    assert zeros == int(np.floor((W * t[-1] - np.pi / 2) / np.pi)) + 1
    assert an.passings(traj)[0] == zeros
    lo, hi = 40.0, 200.0
    sub = an.passings(traj, start=lo, stop=hi)[0]
    tw = t[(t >= lo) & (t <= hi)]
    assert sub == count_roots(0.0, W * tw[-1]) - count_roots(0.0, W * tw[0])
    lc = an.limit_cycle(traj, omega_n=1.0)
    assert lc.periodic[0] and abs(lc.period[0] / (2 * np.pi / W) - 1) < 1e-6
    assert an.cycle_type(traj)[0] == "passing"


def test_worm_cycle_of_four_spheres():
    """Four-sphere chain in which the first and third sphere exchange places every shape cycle ts = 15
    (the second stays): 3 passings per ts (counted from the closed form: cos x = 0.3, cos x = -0.3,
    cos x = 0 with x = pi tau / ts), labelled period 2 ts, type 'worm'.  The same chain with the
    second and third exchanging is a plain 'passing' cycle (1 passing per ts); both also in a window from
    a third of the run on."""
    ts = 15.0
    t = np.arange(int(round(24 * ts / STEP))) * STEP
    worm = four_chain(t, ts, "worm")
    adj = four_chain(t, ts, "adjacent")
    traj = make_traj(t, *stack(worm, adj))
    x_end = np.pi * t[-1] / ts
    want_worm = count_roots(0.3, x_end) + count_roots(-0.3, x_end) + count_roots(0.0, x_end)
    want_adj = count_roots(0.0, x_end)
    np.testing.assert_array_equal(an.passings(traj), [want_worm, want_adj])
    lc = an.limit_cycle(traj, omega_n=1.0)
    assert lc.periodic.all()
    np.testing.assert_allclose(lc.period, [2 * ts, 2 * ts], rtol=1e-6)
    assert list(an.cycle_type(traj)) == ["worm", "passing"]
    assert an.cycle_type(make_traj(t, *worm))[0] == "worm"  # alone as in the batch
    assert list(an.cycle_type(traj, start=t[-1] / 3)) == ["worm", "passing"]  # in a window that starts late


# --------------------------------------------------------------------------- batching and failures

def _mixed_batch(t):
    return stack(rotation(t), drafting(t, noise=1e-5), passing3(t), irregular(t),
                 drafting(t, noise=1e-5, seed=3, w=0.41, a1=0.05, a2=0.08, a3=0.03), lapping(t))


def _all_results(traj):
    lc = an.limit_cycle(traj, omega_n=0.97)
    om, a, b = an.spectrum(traj)
    fit = an.fit_harmonics(traj)
    return {
        "angle": an.angle(traj), "velocity": an.angular_velocity(traj),
        "mean": an.mean_frequency(traj), "mean_w": an.mean_frequency(traj, start=20.0, stop=300.0),
        "a": a, "b": b, "omega": fit.omega, "amp": fit.amplitude, "ratios": an.harmonic_ratios(traj),
        "period": lc.period, "lag": lc.lag, "freq": lc.mean_frequency, "vel": lc.velocity_range,
        "periodic": lc.periodic, "passings": an.passings(traj), "type": an.cycle_type(traj),
    }


def _assert_same(got, want):
    for key in want:
        w, gt = np.asarray(want[key]), np.asarray(got[key])
        assert gt.shape == w.shape, key
        if w.dtype.kind in "fc":
            np.testing.assert_allclose(gt, w, rtol=1e-12, atol=1e-13, equal_nan=True, err_msg=key)
        else:
            np.testing.assert_array_equal(gt, w, err_msg=key)


def test_results_do_not_depend_on_batching():
    """Six different ensembles analysed together, alone, and in reversed order give the same
    per-ensemble results (to 1e-12 relative; identical strings, flags and counts)."""
    t = grid(22)
    phi, r = _mixed_batch(t)
    batch = _all_results(make_traj(t, phi, r))
    assert list(batch["type"]) == ["regular", "drafting", "passing", "irregular", "drafting", "passing"]
    axes = {"angle": 1, "velocity": 1, "a": 1, "b": 1, "amp": 1}  # ensemble axis; 0 for the rest
    for i in range(phi.shape[1]):
        alone = _all_results(make_traj(t, phi[:, i:i + 1], r[:, i:i + 1]))
        _assert_same(alone, {k: np.take(v, [i], axis=axes.get(k, 0)) for k, v in batch.items()})
    rev = _all_results(make_traj(t, phi[:, ::-1], r[:, ::-1]))
    _assert_same(rev, {k: np.flip(v, axis=axes.get(k, 0)) for k, v in batch.items()})


def test_failed_ensembles_give_nan_and_leave_the_others_alone():
    """Ensemble 0 failed (status OVERLAP) and frozen from frame 1000 on: NaN mean frequency, spectrum,
    omega*, harmonic ratios and limit-cycle quantities, type 'failed'; ensemble 1 gets exactly what it
    gets in a batch without the failed one."""
    t = grid(22)
    phi, r = stack(drafting(t, noise=1e-5), passing3(t))
    phi[1000:, 0] = phi[1000, 0]
    r[1000:, 0] = r[1000, 0]
    traj = make_traj(t, phi, r, status=[int(wv.Status.OVERLAP), 0])
    assert np.isnan(an.mean_frequency(traj)[0])
    _, a, b = an.spectrum(traj)
    assert np.isnan(a[:, 0]).all() and np.isnan(b[:, 0]).all()
    assert np.isnan(an.characteristic_frequency(traj)[0])
    assert np.isnan(an.harmonic_ratios(traj)[0]).all()
    lc = an.limit_cycle(traj, omega_n=1.0)
    assert not lc.periodic[0] and np.isnan(lc.period[0]) and np.isnan(lc.mean_frequency[0])
    assert np.isnan(lc.velocity_range[0]).all()
    assert list(an.cycle_type(traj)) == ["failed", "passing"]
    good = _all_results(make_traj(t, phi[:, 1:], r[:, 1:]))
    both = _all_results(traj)
    assert np.isfinite(both["mean"][1]) and np.isfinite(both["omega"][1])
    for key in ("mean", "omega", "period", "freq", "passings"):
        np.testing.assert_allclose(both[key][1:], good[key], rtol=1e-12, err_msg=key)


def test_rejects_a_non_uniform_time_grid_and_a_short_window():
    t = grid(5)
    phi, r = rotation(t)
    bad = make_traj(np.concatenate([t[:-1], [t[-1] + 0.01]]), phi, r)
    with pytest.raises(ValueError, match="uniform"):
        an.mean_frequency(bad)
    with pytest.raises(ValueError, match="window"):
        an.mean_frequency(make_traj(t, phi, r), start=t[-1] + 1.0)


def test_a_window_reaching_exactly_the_ends_of_the_run_is_the_whole_run():
    """Bounds at the first and last frame (up to rounding of the grid) select every frame: the
    slope is the least-squares slope of all frames, computed here by numpy.polyfit."""
    t = grid(6)
    phi, r = drafting(t, n=3)
    traj = make_traj(t, phi, r)
    whole = np.polyfit(t, phi.mean(axis=-1)[:, 0], 1)[0]
    for start, stop in ((None, None), (t[0], t[-1]), (t[0] - 1e-12, t[-1] * (1 + 1e-15))):
        assert an.mean_frequency(traj, start, stop)[0] == pytest.approx(whole, rel=1e-12)


# --------------------------------------------------------------------------- a real run

def test_mean_frequency_of_a_simulated_regular_cluster_is_omega_n():
    """An unperturbed regular cluster (N = 3, R = 10, K = 10, RPY) integrated by RK4 with dt = 0.005
    (truncation error ~1e-10 in the angle over tau = 50) rotates at Omega_N: mean_frequency equals
    regular_frequency to 1e-9, and the cycle is 'regular'."""
    scene = wv.Scene(3, 10.0, 10.0)
    traj = wv.simulate(scene, wv.regular_cluster(scene), t_end=50.0, dt=0.005, record_every=10)
    assert abs(an.mean_frequency(traj)[0] - wv.regular_frequency(scene)) < 1e-9
    assert an.cycle_type(traj)[0] == "regular"


def _probe_traj():
    t = grid(6)
    return make_traj(t, *drafting(t, n=3))


@pytest.mark.parametrize("call, message", [
    (lambda tr: an.spectrum(tr, particle=3), r"particle = 3 is invalid: must be an integer in \[0, 3\)"),
    (lambda tr: an.fit_harmonics(tr, particle=-1), r"particle = -1 is invalid"),
    (lambda tr: an.spectrum(tr, omega_mean=np.ones(5)), r"omega_mean has shape \(5,\); expected a scalar or \(1,\)"),
    (lambda tr: an.fit_harmonics(tr, omega=0.0), r"omega = 0.0 is invalid: a starting fundamental must lie in \(0, "),
    (lambda tr: an.fit_harmonics(tr, pad=0), "pad = 0 is invalid"),
    (lambda tr: an.fit_harmonics(tr, iterations=-3), "iterations = -3 is invalid"),
    (lambda tr: an.fit_harmonics(tr, peak_threshold=float("nan")), "peak_threshold = nan is invalid"),
    (lambda tr: an.harmonic_ratios(tr, harmonics="5"), "harmonics = '5' is invalid"),
    (lambda tr: an.limit_cycle(tr, min_returns=1.5), "min_returns = 1.5 is invalid"),
    (lambda tr: an.limit_cycle(tr, omega_n=-5.0), "omega_n = -5.0 is invalid"),
    (lambda tr: an.mean_frequency(tr, start="a"), "start = 'a' is invalid"),
    (lambda tr: an.mean_frequency(tr, start=1e4), r"the window start = 10000 lies outside the run \[0, "),
    (lambda tr: an.spectrum(tr, stop=1e4),
     r"the window stop = 10000 lies outside the run \[0, .*None for the run's last"),
    (lambda tr: an.limit_cycle(tr, start=-1.0), r"the window start = -1 lies outside the run"),
    (lambda tr: an.mean_frequency(tr, start=0.7, stop=0.6), r"the window start = 0.7, stop = 0.6 holds 0 frames"),
    (lambda tr: an.spectrum(tr, window=np.ones(3)), r"a window array must have shape \("),
    (lambda tr: an.mean_frequency(wv.Trajectory(**{**tr.__dict__, "status": np.zeros(5, np.int32)})),
     r"trajectory status has shape \(5,\); expected \(E,\) = \(1,\)"),
])
def test_bad_analysis_arguments_are_refused_by_name(call, message):
    with pytest.raises(ValueError, match=message):
        call(_probe_traj())


def test_analysis_of_something_that_is_not_a_trajectory_is_a_type_error():
    for f in (an.angle, an.radial_displacement, an.mean_frequency):
        with pytest.raises(TypeError, match="traj must be a Trajectory"):
            f("traj")


def test_a_window_given_as_a_list_is_the_same_taper_as_the_array():
    tr = _probe_traj()
    m = len(tr.t)
    taper = np.hanning(m)
    np.testing.assert_array_equal(an.spectrum(tr, window=list(taper))[1], an.spectrum(tr, window=taper)[1])
    omega = an.fit_harmonics(tr).omega
    np.testing.assert_allclose(an.fit_harmonics(tr, harmonics=np.int64(5)).omega, omega, rtol=0)


def test_a_nan_frequency_marks_an_ensemble_without_one():
    """mean_frequency gives NaN for a failed ensemble; passing it on as omega_mean or omega must leave that
    ensemble NaN and the other as with a scalar (not refuse the array)."""
    t = grid(6)
    phi, r = drafting(t, n=3)
    tr = make_traj(t, np.concatenate([phi, phi], axis=1), np.concatenate([r, r], axis=1))
    _, a, _ = an.spectrum(tr, omega_mean=np.array([OMEGA, np.nan]))
    _, a1, _ = an.spectrum(tr, omega_mean=OMEGA)
    assert np.isnan(a[:, 1]).all()
    np.testing.assert_array_equal(a[:, 0], a1[:, 0])
    fit = an.fit_harmonics(tr, omega=np.array([W, np.nan]))
    assert np.isnan(fit.omega[1]) and fit.omega[0] == pytest.approx(W, rel=1e-6)
    with pytest.raises(ValueError, match="must be finite"):
        an.spectrum(tr, omega_mean=np.array([OMEGA, np.inf]))


def test_frames_in_window_counts_a_start_on_a_frame_despite_rounding_in_the_times():
    """Frames every 0.1 tau to 10 (times summed up, so 5.0 is 5.000000000000002 or 4.999999999999998):
    a window from 5 holds the 51 frames 5.0, 5.1, ..., 10.0, one from 5.05 the 50 after it."""
    t = np.cumsum(np.full(101, 0.1)) - 0.1
    assert t[50] != 5.0
    assert an.frames_in_window(t, 5.0) == 51 and an.frames_in_window(t * (1 - 1e-15), 5.0) == 51
    assert an.frames_in_window(t, 5.05) == 50 and an.frames_in_window(t, 0.0) == 101
