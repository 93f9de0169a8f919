"""Modal analysis: invariants, Arnoldi vs dense, Kundur Example 12.6, two-area modes."""

from __future__ import annotations

import numpy as np
import pytest

from pssynth import cases
from pssynth.powersys import linearize, solve_power_flow
from pssynth.powersys.modal import modal_analysis, plot_mode_shape, plot_participation, plot_s_plane


def _modes(name, **kw):
    c = cases.load(name)
    lin = linearize(c, solve_power_flow(c), **kw)
    return lin, modal_analysis(lin, areas={g.name: c.bus(g.bus).area for g in c.generators})


@pytest.fixture(scope="module")
def two_area():
    return _modes("two-area")


def test_eigenvectors_are_biorthonormal_and_participation_sums_to_one(two_area):
    lin, m = two_area
    A = np.asarray(lin.A)
    for i in range(len(m)):
        lam, phi, psi = m.eigenvalues[i], m.right[:, i], m.left[i]
        assert np.linalg.norm(A @ phi - lam * phi) < 1e-8 * max(1, abs(lam))
        assert np.linalg.norm(psi @ A - lam * psi) < 1e-6 * max(1, abs(lam)) * np.linalg.norm(psi)
        assert psi @ phi == pytest.approx(1.0)
    np.testing.assert_allclose(m.participation.sum(axis=0), 1.0)
    assert np.sort_complex(m.eigenvalues) == pytest.approx(np.sort_complex(np.linalg.eigvals(A)))


def test_arnoldi_finds_the_electromechanical_modes(two_area):
    lin, m = two_area
    ma = modal_analysis(lin, method="arnoldi", shifts=[1j * 7.0, 1j * 10.0], k=6)
    for i in m.electromechanical():
        lam = m.eigenvalues[i]
        if lam.imag > 0:
            assert np.min(np.abs(ma.eigenvalues - lam)) < 1e-7
    np.testing.assert_allclose(ma.participation.sum(axis=0), 1.0)


def test_two_area_has_one_interarea_and_two_local_modes(two_area):
    _, m = two_area
    em = [i for i in m.electromechanical() if m.eigenvalues[i].imag > 0]
    kinds = sorted(m.kind[i] for i in em)
    assert kinds == ["inter-area", "local", "local"]
    ia = m.interarea()
    g1, g2 = m.groups[ia]
    assert {frozenset(g1), frozenset(g2)} == {frozenset({"G1", "G2"}), frozenset({"G3", "G4"})}
    # the 380 kV tie is stiff: the inter-area mode lies well above Kundur's 0.55 Hz
    assert m.f_hz[ia] > 0.8
    assert "zero" in m.kind


def test_weak_variant_has_a_lightly_damped_interarea_mode():
    _, m = _modes("two-area-weak")
    assert m.zeta[m.interarea()] < 0.05


def test_kundur_manual_reproduces_example_12_6():
    """Kundur, Example 12.6, Table E12.3 (manual excitation): inter-area
    −0.111 ± j3.43 (0.545 Hz, ζ 0.032); local −0.492 ± j6.82 (1.087 Hz, ζ 0.072) and
    −0.506 ± j7.02 (1.117 Hz, ζ 0.072). Frequencies within 2 %; damping within 0.02."""
    _, m = _modes("kundur-manual")
    ia = m.interarea()
    assert m.f_hz[ia] == pytest.approx(0.545, rel=0.02)
    assert m.zeta[ia] == pytest.approx(0.032, abs=0.01)
    local = sorted(m.f_hz[i] for i in m.electromechanical()
                   if m.kind[i] == "local" and m.eigenvalues[i].imag > 0)
    assert local == pytest.approx([1.087, 1.117], rel=0.02)
    for i in m.electromechanical():
        if m.kind[i] == "local":
            assert m.zeta[i] == pytest.approx(0.072, abs=0.02)


def test_plots(tmp_path, two_area):
    _, m = two_area
    i = m.interarea()
    for fn, path in ((lambda p: plot_s_plane({"a": m}, path=p), "s.png"),
                     (lambda p: plot_participation(m, i, path=p), "p.png"),
                     (lambda p: plot_mode_shape(m, i, path=p), "c.png")):
        fn(tmp_path / path)
        assert (tmp_path / path).read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("name, n_interarea", [("two-area", 1), ("kundur", 1), ("ieee68", 4)])
def test_labels_without_areas_match_labels_with_areas(name, n_interarea):
    """Without area data the coherent groups of the slowest speed shapes stand in for the
    areas: the same local / inter-area labels as with the case's areas (the 16-machine
    NETS-NYPS system: its four inter-area modes, 0.39-0.79 Hz, and ten local ones)."""
    import dataclasses

    from pssynth import cases
    from pssynth.powersys import linearize, solve_power_flow
    from pssynth.powersys.modal import modal_analysis

    c = cases.load(name)
    lin = linearize(c, solve_power_flow(c))
    with_areas = modal_analysis(lin, areas={g.name: c.bus(g.bus).area for g in c.generators})
    # the case with its areas removed, classified as the CLI does (no areas)
    c0 = c.replace(buses=tuple(dataclasses.replace(b, area="") for b in c.buses))
    without = modal_analysis(linearize(c0, solve_power_flow(c0)), areas=None)
    assert with_areas.kind == without.kind
    em = [i for i in without.electromechanical() if without.eigenvalues[i].imag > 0]
    assert sum(without.kind[i] == "inter-area" for i in em) == n_interarea
    slowest = min(em, key=lambda i: without.f_hz[i])
    assert without.kind[slowest] == "inter-area"
