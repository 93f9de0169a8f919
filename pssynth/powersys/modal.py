"""Modal analysis of a linear model: eigenvalues, damping, participation, mode shapes.

Every mode has one index shared by its eigenvalue, frequency, damping ratio, right and
left eigenvectors, participation factors and speed mode shape. Electromechanical modes
(rotor-angle/speed participation dominant, 0.05–4 Hz) are classified as local or
inter-area by the coherent groups of their speed mode shape (dissertation Sec. 3.3;
Kundur Ch. 12). Small systems are solved densely; large ones by shift-invert Arnoldi
around chosen points of the complex plane (as the PSD program does).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
import scipy.linalg as sla

from pssynth.errors import CaseDataError, OptionError

#: Frequency band of electromechanical modes (Hz).
EM_BAND_HZ = (0.05, 4.0)


@dataclass(frozen=True)
class ModalResult:
    """Modes of a linear model (ordered by increasing damping ratio of the oscillatory
    modes, then the real modes by increasing real part magnitude).

    Attributes
    ----------
    eigenvalues : ndarray (complex)
    f_hz, zeta : ndarray
        Frequency |Im λ|/2π and damping ratio −Re λ/|λ| (1 for a real stable λ).
    right, left : ndarray
        Right eigenvectors (columns) and left eigenvectors (rows, ψ A = λ ψ, ψ φ = 1).
    participation : ndarray
        |φ_ki ψ_ik| normalised to sum 1 per mode (states × modes).
    state_names : tuple of str
    kind : tuple of str
        Per mode: ``"inter-area"``, ``"local"``, ``"zero"`` (the rigid-angle mode),
        ``"other"``.
    speed_shape : ndarray (complex)
        Speed components of each right eigenvector, generators × modes, normalised to
        the largest entry.
    generators : tuple of str
        Row labels of ``speed_shape``.
    """

    eigenvalues: np.ndarray
    f_hz: np.ndarray
    zeta: np.ndarray
    right: np.ndarray
    left: np.ndarray
    participation: np.ndarray
    state_names: tuple[str, ...]
    kind: tuple[str, ...]
    speed_shape: np.ndarray
    generators: tuple[str, ...]
    groups: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...] = field(default=())
    method: str = "dense"

    def __post_init__(self) -> None:
        for k in ("eigenvalues", "f_hz", "zeta", "right", "left", "participation",
                  "speed_shape"):
            a = np.array(getattr(self, k))
            a.setflags(write=False)
            object.__setattr__(self, k, a)

    def __len__(self) -> int:
        return len(self.eigenvalues)

    def top_states(self, i: int, k: int = 4) -> list[tuple[str, float]]:
        """The ``k`` states with the largest participation in mode ``i``."""
        p = self.participation[:, i]
        order = np.argsort(p)[::-1][:k]
        return [(self.state_names[j], float(p[j])) for j in order]

    def electromechanical(self) -> list[int]:
        """Indices of the local and inter-area modes (one per conjugate pair)."""
        return [i for i, kd in enumerate(self.kind) if kd in ("local", "inter-area")]

    def least_damped(self, kinds: Sequence[str] = ("local", "inter-area")) -> int | None:
        """Index of the least damped mode among ``kinds``."""
        idx = [i for i, kd in enumerate(self.kind) if kd in kinds]
        return min(idx, key=lambda i: self.zeta[i]) if idx else None

    def interarea(self) -> int | None:
        """Index of the least damped inter-area mode (None if none was found)."""
        return self.least_damped(("inter-area",))

    def to_records(self, *, oscillatory_only: bool = False, top: int = 4) -> list[dict]:
        """One dict per mode (the ``pssynth modes --json`` list)."""
        out = []
        for i, lam in enumerate(self.eigenvalues):
            if oscillatory_only and lam.imag <= 0:
                continue
            rec = {"index": i, "real": float(lam.real), "imag": float(lam.imag),
                   "f_hz": float(self.f_hz[i]), "zeta": float(self.zeta[i]),
                   "kind": self.kind[i],
                   "participation": [{"state": s, "factor": p}
                                     for s, p in self.top_states(i, top)]}
            if self.groups and self.groups[i][0]:
                rec["groups"] = [list(self.groups[i][0]), list(self.groups[i][1])]
            out.append(rec)
        return out

    def to_dataframe(self, **kw):
        import pandas as pd

        recs = self.to_records(**kw)
        for r in recs:
            r["participation"] = ", ".join(f"{p['state']} {p['factor']:.2f}"
                                           for p in r["participation"])
            r.pop("groups", None)
        return pd.DataFrame.from_records(recs)


def _damping(lam: np.ndarray) -> np.ndarray:
    mag = np.abs(lam)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(mag > 0, -lam.real / mag, 1.0)
    return z


def _dense(A: np.ndarray):
    lam, vl, vr = sla.eig(A, left=True, right=True)
    # left eigenvectors as rows, scaled so that ψ_i φ_i = 1
    W = vl.conj().T
    s = np.einsum("ij,ji->i", W, vr)
    W = W / s[:, None]
    return lam, vr, W


def _arnoldi(A: np.ndarray, shifts: Sequence[complex], k: int):
    import scipy.sparse as sp
    from scipy.sparse.linalg import eigs

    As = sp.csc_matrix(A)
    lams, vecs = [], []
    for s in shifts:
        kk = min(k, A.shape[0] - 2)
        lam, v = eigs(As, k=kk, sigma=s, which="LM")
        lams.append(lam)
        vecs.append(v)
    lam = np.concatenate(lams)
    V = np.concatenate(vecs, axis=1)
    # de-duplicate eigenvalues found from several shifts
    keep: list[int] = []
    for i, l in enumerate(lam):
        if all(abs(l - lam[j]) > 1e-8 * max(1.0, abs(l)) for j in keep):
            keep.append(i)
    lam, V = lam[keep], V[:, keep]
    # left eigenvectors by inverse iteration on Aᵀ at each eigenvalue
    W = np.zeros((len(lam), A.shape[0]), dtype=complex)
    n = A.shape[0]
    for i, l in enumerate(lam):
        M = (A.T - (l + 1e-10 * max(1.0, abs(l))) * np.eye(n)).astype(complex)
        lu = sla.lu_factor(M)
        w = np.random.default_rng(i).standard_normal(n).astype(complex)
        for _ in range(3):
            w = sla.lu_solve(lu, w)
            w /= np.linalg.norm(w)
        # w solves (Aᵀ − λI) w ≈ 0, i.e. ψ = wᵀ is a left eigenvector: ψ A = λ ψ
        W[i] = w / (w @ V[:, i])
    return lam, V, W


def modal_analysis(lin, *, method: str = "auto", shifts: Sequence[complex] | None = None,
                   k: int = 12, areas: Mapping[str, str] | None = None,
                   em_band_hz: tuple[float, float] = EM_BAND_HZ,
                   em_share: float = 0.25) -> ModalResult:
    """Eigen-analysis of ``lin`` (a :class:`~pssynth.powersys.linearize.LinearModel`).

    Parameters
    ----------
    lin : LinearModel
        Needs ``A``, ``state_names`` (``G.delta``/``G.omega`` names for the
        electromechanical classification) and ``partition``.
    method : {"auto", "dense", "arnoldi"}
        ``auto`` is dense up to 600 states.
    shifts : sequence of complex, optional
        Shift points for Arnoldi (default: j·2π·{0.3, 0.8, 1.5} rad/s).
    k : int
        Eigenvalues per shift for Arnoldi.
    areas : mapping generator → area, optional
        A mode whose two opposing groups of dominant speed components lie in different
        areas is inter-area, else local. Without areas (or with one), the areas are the
        coherent groups of the slowest modes (:func:`slow_coherent_groups`).
    em_band_hz : (float, float)
        Frequency band of electromechanical modes.
    em_share : float
        Least share of the participation in angle and speed states for a mode to count
        as electromechanical.

    Returns
    -------
    ModalResult
    """
    A = np.asarray(lin.A, dtype=float)
    n = A.shape[0]
    if n == 0:
        raise CaseDataError("modal analysis: the model has no states", field="A", value=0)
    if method == "auto":
        method = "dense" if n <= 600 else "arnoldi"
    if method == "dense":
        lam, V, W = _dense(A)
    elif method == "arnoldi":
        sh = shifts if shifts is not None else [2j * np.pi * f for f in (0.3, 0.8, 1.5)]
        lam, V, W = _arnoldi(A, sh, k)
    else:
        raise OptionError(f"modal analysis: method must be auto, dense or arnoldi, got "
                          f"{method!r}", field="method", value=method)
    names = tuple(lin.state_names)
    P = np.abs(V * W.T)
    P = P / np.maximum(P.sum(axis=0, keepdims=True), 1e-300)
    f_hz = np.abs(lam.imag) / (2 * np.pi)
    zeta = _damping(lam)
    gens = tuple(lin.partition)
    w_idx = [names.index(f"{g}.omega") if f"{g}.omega" in names else -1 for g in gens]
    have_speed = [i for i, j in enumerate(w_idx) if j >= 0]
    shape = np.zeros((len(gens), len(lam)), dtype=complex)
    for gi in have_speed:
        shape[gi] = V[w_idx[gi]]
    mx = np.max(np.abs(shape), axis=0)
    shape = shape / np.where(mx > 0, mx, 1.0)
    mech = np.array([nm.endswith((".delta", ".omega")) for nm in names])
    em_share_of = np.array([float(P[mech, i].sum()) for i in range(len(lam))])
    em_modes = [i for i, l in enumerate(lam)
                if l.imag > 0 and em_band_hz[0] <= f_hz[i] <= em_band_hz[1]
                and em_share_of[i] >= em_share and len(have_speed) >= 2]
    if not areas or len(set(areas.values())) < 2:
        # no areas: the coherent groups of the slowest modes' speed shapes stand in
        areas = slow_coherent_groups(shape, gens, f_hz, em_modes, have_speed)
    kinds, groups = [], []
    for i, l in enumerate(lam):
        em = em_share_of[i]
        g1: tuple[str, ...] = ()
        g2: tuple[str, ...] = ()
        if abs(l) < 1e-6 * max(1.0, np.abs(lam).max()) and em > 0.5:
            kinds.append("zero")
        elif (l.imag != 0 and em_band_hz[0] <= f_hz[i] <= em_band_hz[1] and em >= em_share
              and len(have_speed) >= 2):
            g1, g2 = _coherent_groups(shape[:, i], gens)
            if not g1 or not g2:
                kinds.append("other")
            elif areas:
                a1 = {areas.get(g, "") for g in g1}
                a2 = {areas.get(g, "") for g in g2}
                kinds.append("inter-area" if a1.isdisjoint(a2) and len(a1 | a2) > 1
                             and (len(g1) > 1 or len(g2) > 1) else "local")
            else:
                kinds.append("inter-area" if len(g1) >= 2 and len(g2) >= 2 else "local")
        else:
            kinds.append("other")
        groups.append((g1, g2))
    # order: oscillatory (Im > 0 first of each pair) by damping, then the rest
    order = sorted(range(len(lam)), key=lambda i: (0 if lam[i].imag > 0 else
                                                   (2 if lam[i].imag == 0 else 1),
                                                   zeta[i], -lam[i].real))
    return ModalResult(eigenvalues=lam[order], f_hz=f_hz[order], zeta=zeta[order],
                       right=V[:, order], left=W[order], participation=P[:, order],
                       state_names=names, kind=tuple(kinds[i] for i in order),
                       speed_shape=shape[:, order], generators=gens,
                       groups=tuple(groups[i] for i in order), method=method)


def slow_coherent_groups(shape: np.ndarray, gens: Sequence[str], f_hz: np.ndarray,
                         em_modes: Sequence[int], have_speed: Sequence[int]
                         ) -> dict[str, str]:
    """Coherent groups of generators from the speed shapes of the slowest modes.

    Parameters
    ----------
    shape : ndarray (complex)
        Speed mode shapes, generators × modes.
    gens : sequence of str
        Row labels of ``shape``.
    f_hz : ndarray
        Frequency of every mode.
    em_modes : sequence of int
        The electromechanical modes (one of each conjugate pair).
    have_speed : sequence of int
        Rows of the generators with a speed state.

    Returns
    -------
    dict
        Generator → group label (``"C1"``, ``"C2"`` ...); empty with fewer than two
        electromechanical modes.

    Notes
    -----
    Slow coherency (Chow's grouping): with r groups, the rigid mode (all speeds equal)
    and the r − 1 slowest electromechanical modes, each rotated so that its largest
    speed component is real, form V (generators × r). Column-pivoted QR of Vᵀ picks r
    reference generators; every generator joins the reference whose row of
    V·V_ref⁻¹ has its largest entry. The number of groups is set by the largest
    frequency ratio between consecutive electromechanical modes: the modes below it
    are the inter-group ones (r − 1 of them, at most half the generators).
    """
    from scipy.linalg import qr

    em = sorted(em_modes, key=lambda i: f_hz[i])
    rows = list(have_speed)
    if len(em) < 2 or len(rows) < 3:
        return {}
    f = np.array([f_hz[i] for i in em])
    kmax = max(1, min(len(em) - 1, len(rows) // 2))
    ratios = f[1:kmax + 1] / np.maximum(f[:kmax], 1e-9)
    r1 = int(np.argmax(ratios)) + 1           # modes below the largest gap
    cols = [np.ones(len(rows))]
    for i in em[:r1]:
        v = shape[rows, i]
        v = v * np.exp(-1j * np.angle(v[int(np.argmax(np.abs(v)))]))
        cols.append(v.real)
    V = np.column_stack(cols)
    _, _, piv = qr(V.T, pivoting=True, mode="economic")
    ref = piv[:V.shape[1]]
    L = V @ np.linalg.pinv(V[ref])
    lab = np.argmax(L, axis=1)
    return {gens[rows[k]]: f"C{int(lab[k]) + 1}" for k in range(len(rows))}


def _coherent_groups(shape: np.ndarray, gens: Sequence[str], *, rel: float = 0.2
                     ) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """Split the generators that take part in a mode into two opposing groups.

    A generator takes part when its speed component exceeds ``rel`` of the largest;
    it belongs to the group of the largest component when their phases differ by less
    than 90°, to the opposing group otherwise. When no opposing generator reaches ``rel``
    of the largest (one machine, or one tight group, swinging against the rest of a large
    system, whose inertia keeps every other speed small), the opposing group is taken
    relative to the largest opposing component instead: the machines opposing the
    reference that exceed ``rel`` of the strongest of them.
    """
    mag = np.abs(shape)
    if mag.max() == 0:
        return (), ()
    ref = shape[int(np.argmax(mag))]
    same = np.real(shape * np.conj(ref)) >= 0
    a = [g for g, c, s in zip(gens, shape, same) if s and abs(c) >= rel * mag.max()]
    b = [g for g, c, s in zip(gens, shape, same) if not s and abs(c) >= rel * mag.max()]
    if not b and (~same).any():
        top = mag[~same].max()
        b = [g for g, c, s in zip(gens, shape, same) if not s and abs(c) >= rel * top]
    return tuple(a), tuple(b)


# ------------------------------------------------------------------------------ plots

def plot_s_plane(results: Mapping[str, ModalResult], *, path=None, zeta_lines=(0.05, 0.1, 0.2),
                 f_max_hz: float = 3.0, sigma_min: float | None = None, title: str = ""):
    """s-plane map of one or more modal results with damping-ratio lines.

    Parameters
    ----------
    results : mapping label → ModalResult
        E.g. ``{"no PSS": m0, "static LMI": m1}``.
    path : path, optional
        Write a PNG there.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    wmax = 2 * np.pi * f_max_hz
    markers = ["x", "o", "s", "^", "d", "v", "*"]
    lo = 0.0
    for k, (label, m) in enumerate(results.items()):
        lam = m.eigenvalues
        sel = (np.abs(lam.imag) <= wmax) & (lam.real > (sigma_min if sigma_min else -np.inf))
        sel &= lam.imag >= 0
        ax.plot(lam.real[sel], lam.imag[sel] / (2 * np.pi), markers[k % len(markers)],
                mfc="none" if markers[k % len(markers)] != "x" else None, label=label, ms=7)
        for i in m.electromechanical():
            if lam[i].imag > 0:
                ax.annotate(m.kind[i], (lam[i].real, lam[i].imag / (2 * np.pi)), fontsize=7,
                            xytext=(3, 3), textcoords="offset points")
        if sel.any():
            lo = min(lo, float(lam.real[sel].min()))
    lo = sigma_min if sigma_min is not None else lo * 1.1 - 0.1
    for z in zeta_lines:
        # σ = −ζ ω_n, ω = ω_n √(1 − ζ²): the line ω = −σ √(1−ζ²)/ζ
        s = np.linspace(lo, 0, 50)
        ax.plot(s, -s * np.sqrt(1 - z * z) / z / (2 * np.pi), "k--", lw=0.7, alpha=0.6)
        xs = max(lo, -z * wmax / np.sqrt(1 - z * z))
        ax.text(xs, -xs * np.sqrt(1 - z * z) / z / (2 * np.pi), f"ζ={z:g}", fontsize=7)
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlim(lo, max(0.5, -0.05 * lo))
    ax.set_ylim(0, f_max_hz)
    ax.set_xlabel("real part σ (1/s)")
    ax.set_ylabel("frequency (Hz)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left")
    ax.set_title(title or "eigenvalues (upper half plane)")
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def plot_participation(m: ModalResult, i: int, *, top: int = 10, path=None):
    """Bar chart of the largest participation factors of mode ``i``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    st = m.top_states(i, top)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.bar([s for s, _ in st], [p for _, p in st])
    ax.set_ylabel("participation factor")
    ax.set_title(f"mode {i}: {m.f_hz[i]:.3f} Hz, ζ = {m.zeta[i]:.3f} ({m.kind[i]})")
    ax.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def plot_mode_shape(m: ModalResult, i: int, *, path=None):
    """Compass plot of the speed mode shape of mode ``i``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(4.5, 4.5))
    ax = fig.add_subplot(projection="polar")
    for g, c in zip(m.generators, m.speed_shape[:, i]):
        ax.annotate("", xy=(np.angle(c), abs(c)), xytext=(0, 0),
                    arrowprops=dict(arrowstyle="->", lw=1.5))
        ax.text(np.angle(c), abs(c) * 1.08, g, fontsize=9, ha="center")
    ax.set_rmax(1.15)
    ax.set_title(f"speed mode shape, {m.f_hz[i]:.3f} Hz ({m.kind[i]})", fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig
