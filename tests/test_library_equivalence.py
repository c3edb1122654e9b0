"""Hand-written numerics against the installed libraries that could serve instead (issue 15): where the pipeline
uses its own version, it must give the library's answer; where it switched to the library, the bits are the old
ones (the committed models and metrics stay as they are)."""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

control = pytest.importorskip("control")


def _augmented_expm_zoh(A, B, dt):
    """The hand-written ZOH that ``discretise_zoh`` replaced by ``scipy.signal.cont2discrete``."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A * dt
    M[:n, n:] = B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n:]


def _delay_chain_model(seed=3, n_modal=12, n_chain=6):
    """A continuous model with a modal part driven through a Pade-like chain (block triangular, as an ASE
    model's gust states), stiff enough that expm scales and squares."""
    rng = np.random.default_rng(seed)
    n = n_modal + n_chain
    A = np.zeros((n, n))
    A[:n_modal, :n_modal] = rng.standard_normal((n_modal, n_modal)) * 30.0 - 40.0 * np.eye(n_modal)
    A[n_modal:, n_modal:] = -200.0 * np.eye(n_chain) + 200.0 * np.eye(n_chain, k=-1)
    A[:n_modal, n_modal:] = rng.standard_normal((n_modal, n_chain))
    B = rng.standard_normal((n, 3))
    return A, B


def test_zoh_discretisation_is_the_hand_written_exponential_bit_for_bit():
    from pipeline.io.ase_model import discretise_zoh
    from pipeline.model.toy import toy_ase_model

    model = toy_ase_model(n_modes=2)
    cases = ((model.A, model.B, model.dt), (*_delay_chain_model(), 1e-3), (*_delay_chain_model(4), 0.02),
             (*_delay_chain_model(5, n_modal=200, n_chain=55), 1e-3))     # the size of the default ASE model
    for A, B, dt in cases:
        Ad, Bd = discretise_zoh(A, B, dt)
        old_Ad, old_Bd = _augmented_expm_zoh(A, B, dt)
        assert np.array_equal(Ad, old_Ad) and np.array_equal(Bd, old_Bd)
    # and it is the zero-order hold: a constant input over one sample, integrated exactly (scalar closed form)
    Ad, Bd = discretise_zoh(np.array([[-5.0]]), np.array([[2.0]]), 0.1)
    assert Ad[0, 0] == pytest.approx(np.exp(-0.5), rel=1e-15)
    assert Bd[0, 0] == pytest.approx(2.0 / 5.0 * (1 - np.exp(-0.5)), rel=1e-14)


@pytest.mark.parametrize("order", range(1, 13))
def test_pade_delay_coefficients_are_python_controls(order):
    """The (order-1, order) approximant of exp(-p T): python-control's ``pade(T, order, numdeg=order-1)``
    normalised to a unit constant term, within 1e-14 relative; the responses within 1e-12."""
    from pipeline.model.rfa import pade_delay_coefficients, pade_delay_response

    for delay in (1e-3, 0.0137, 0.2, 1.5):
        num, den = pade_delay_coefficients(delay, order)
        num_c, den_c = (np.asarray(c, dtype=float)[::-1] for c in control.pade(delay, order, numdeg=order - 1))
        num_c, den_c = num_c / den_c[0], den_c / den_c[0]
        np.testing.assert_allclose(num, num_c, rtol=1e-14, atol=0)
        np.testing.assert_allclose(den, den_c, rtol=1e-14, atol=0)
        k = np.linspace(0.0, 3.0 / delay, 50)
        lib = np.polyval(num_c[::-1], 1j * k) / np.polyval(den_c[::-1], 1j * k)
        np.testing.assert_allclose(pade_delay_response(k, delay, order), lib, rtol=1e-12, atol=1e-14)


def test_actuator_lag_pole_is_the_zoh_of_the_first_order_lag():
    from scipy.signal import cont2discrete

    from pipeline.sim.actuators import lag_pole

    dt, tau = 1e-3, np.array([2e-4, 5e-3, 0.02, 0.0])
    a = lag_pole(tau, dt, tau.size)
    for i, t in enumerate(tau[:3]):
        ad, bd, *_ = cont2discrete((np.array([[-1 / t]]), np.array([[1 / t]]), np.eye(1), np.zeros((1, 1))), dt)
        assert a[i] == pytest.approx(ad[0, 0], abs=1e-15) and 1 - a[i] == pytest.approx(bd[0, 0], abs=1e-15)
    assert a[3] == 0.0                                  # tau = 0: pass-through


def _loop(k: float, dt: float = 0.01):
    """k * ZOH{2 / (s + 1)^3} * z^-1: a discrete loop with one gain and one phase crossing."""
    return k * control.sample_system(control.tf([2], [1, 3, 3, 1]), dt, "zoh") * control.tf([1], [1, 0], dt)


@pytest.mark.parametrize("gain", [1.0, 3.0])
def test_margins_agree_with_the_exact_crossings_and_python_control(gain):
    """The hand margins (linear interpolation on the grid) against the crossings of the exact L root-found,
    and python-control's ``stability_margins`` of the same samples (spline + root finding)."""
    from pipeline.sim.stability import stability_margins

    dt = 0.01
    L = _loop(gain, dt)
    exact = lambda f: complex(L(np.exp(2j * np.pi * f * dt)))  # noqa: E731
    f = np.geomspace(1e-3, 0.5 / dt, 20000)
    samples = L(np.exp(2j * np.pi * f * dt))
    m = stability_margins(f, samples)

    f_phase = brentq(lambda x: exact(x).imag, 0.2, 0.35)
    f_gain = brentq(lambda x: abs(exact(x)) - 1, 0.05, 0.26)
    assert m.gain_margin_db == pytest.approx(-20 * np.log10(-exact(f_phase).real), abs=1e-5)
    assert m.gain_margin_freq_hz == pytest.approx(f_phase, rel=1e-6)
    assert m.phase_margin_deg == pytest.approx(180 - abs(np.degrees(np.angle(exact(f_gain)))), abs=1e-4)
    assert m.phase_margin_freq_hz == pytest.approx(f_gain, rel=1e-6)

    gm, pm, _, w_phase, w_gain, _ = control.stability_margins(control.FRD(samples, 2 * np.pi * f, smooth=True))
    assert m.gain_margin_db == pytest.approx(20 * np.log10(gm), abs=1e-5)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-4)      # phase below -180 deg: both conventions agree
    assert m.gain_margin_freq_hz == pytest.approx(w_phase / (2 * np.pi), rel=1e-6)
    assert m.phase_margin_freq_hz == pytest.approx(w_gain / (2 * np.pi), rel=1e-6)


def test_transfer_matrix_is_python_controls_frequency_response():
    """Both paths of the one frequency-response evaluation (eigen, and Schur for a defective A) against
    python-control's evaluation of the same discrete state space, within 1e-10 relative."""
    from pipeline.io.ase_model import transfer_matrix

    rng = np.random.default_rng(5)
    z = np.exp(1j * np.linspace(0.01, np.pi, 40))
    n = 10
    diagonalisable = rng.standard_normal((n, n)) * 0.25
    defective = np.zeros((n, n))
    defective[:6, :6] = rng.standard_normal((6, 6)) * 0.25
    defective[6:, 6:] = np.eye(4, k=-1)                  # a shift register: all poles at 0, one Jordan block
    defective[:6, 6:] = rng.standard_normal((6, 4))
    assert np.linalg.cond(np.linalg.eig(defective)[1]) > 1e8
    B, C, D = rng.standard_normal((n, 2)), rng.standard_normal((3, n)), rng.standard_normal((3, 2))
    for A in (diagonalisable, defective):
        ours = transfer_matrix(A, B, C, D, z)
        lib = np.moveaxis(control.ss(A, B, C, D, 1e-3)(z), -1, 0)   # (n_y, n_u, n_z) -> (n_z, n_y, n_u)
        np.testing.assert_allclose(ours, lib, rtol=1e-10, atol=1e-12)
