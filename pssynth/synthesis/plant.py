"""Plant data for synthesis: the interconnected plant and the generalized plant.

Both are frozen dataclasses holding read-only copies of their matrices; they validate
shapes and finiteness at construction and raise
:class:`pssynth.errors.SynthesisInputError` naming the field, the expected shape and the
shape found.

Nothing here knows about power systems: an :class:`InterconnectedPlant` is any linear
system split into N subsystems (eqs. 3.6-3.9, 5.1-5.2 of the dissertation)::

    x_i' = A_i x_i + B_i u_i + h_i(t, x),   y_i = C_i x_i,
    h_i  = sum_j (M_ij + dM_ij(t)) x_j,     h_i' h_i <= xi_i^2 x' H_i' H_i x,

and a :class:`GeneralizedPlant` is the standard four-block plant of eq. (4.9)::

    x' = A x + B1 w + B2 u,   z = C1 x + D11 w + D12 u,   y = C2 x + D21 w + D22 u.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from pssynth.errors import SynthesisInputError

__all__ = ["InterconnectedPlant", "GeneralizedPlant", "as_matrix", "block_diag",
           "check_dt", "require_continuous", "check_scenario_set", "scenario_labels"]


# ----------------------------------------------------------------------------- helpers

def as_matrix(name: str, value, shape: tuple[int | None, int | None] | None = None,
              ) -> np.ndarray:
    """Return a read-only float copy of ``value`` as a 2-D array, validated.

    Parameters
    ----------
    name : str
        Field name used in error messages.
    value : array_like
        The matrix. A 1-D array is rejected (ambiguous orientation) unless it is empty.
    shape : tuple, optional
        Expected shape; ``None`` entries are free.

    Raises
    ------
    SynthesisInputError
        If the value is not 2-D, has the wrong shape, or contains NaN/inf.
    """
    try:
        arr = np.array(value, dtype=float, copy=True)
    except (TypeError, ValueError) as exc:
        raise SynthesisInputError(
            f"{name}: expected a real numeric matrix, got {type(value).__name__} ({exc})",
            field=name, expected="real matrix", got=type(value).__name__) from None
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 0) if shape is None else arr.reshape(
            shape[0] or 0, shape[1] or 0)
    if arr.ndim != 2:
        raise SynthesisInputError(
            f"{name}: expected a 2-D matrix, got an array with shape {arr.shape}; "
            f"reshape it explicitly (e.g. to (k, 1) or (1, k))",
            field=name, expected="2-D", got=arr.shape)
    if shape is not None:
        exp = tuple(arr.shape[k] if shape[k] is None else shape[k] for k in range(2))
        if arr.shape != exp:
            raise SynthesisInputError(
                f"{name}: expected shape {exp}, got {arr.shape}",
                field=name, expected=exp, got=arr.shape)
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise SynthesisInputError(
            f"{name}: expected finite entries, got {arr[tuple(bad)]} at index "
            f"{tuple(int(b) for b in bad)}; remove NaN/inf from the model",
            field=name, expected="finite", got="nan/inf")
    arr.setflags(write=False)
    return arr


def block_diag(blocks: Sequence[np.ndarray]) -> np.ndarray:
    """Block-diagonal matrix of possibly empty (0-row or 0-column) blocks."""
    rows = sum(b.shape[0] for b in blocks)
    cols = sum(b.shape[1] for b in blocks)
    out = np.zeros((rows, cols))
    r = c = 0
    for b in blocks:
        out[r:r + b.shape[0], c:c + b.shape[1]] = b
        r += b.shape[0]
        c += b.shape[1]
    return out


def _names(name: str, value, count: int, prefix: str) -> tuple[str, ...]:
    if value is None or len(value) == 0:
        return tuple(f"{prefix}{k}" for k in range(count))
    out = tuple(str(v) for v in value)
    if len(out) != count:
        raise SynthesisInputError(
            f"{name}: expected {count} names, got {len(out)}",
            field=name, expected=count, got=len(out))
    return out


def check_dt(dt) -> float | None:
    """Validate a sampling time: ``None`` (continuous time) or a finite number > 0 (s)."""
    if dt is None:
        return None
    if isinstance(dt, bool):
        raise SynthesisInputError(
            f"dt: expected None (continuous time) or a sampling time > 0 in s, got {dt!r} "
            "(an unspecified sampling time is not accepted)", field="dt",
            expected="None or > 0", got=dt)
    try:
        v = float(dt)
    except (TypeError, ValueError):
        raise SynthesisInputError(f"dt: expected None or a number > 0, got {dt!r}",
                                  field="dt", expected="None or > 0", got=dt) from None
    if not np.isfinite(v) or v <= 0:
        raise SynthesisInputError(f"dt: expected None or a finite sampling time > 0, got "
                                  f"{dt!r}", field="dt", expected="None or > 0", got=dt)
    return v


def require_continuous(plant, routine: str) -> None:
    """Raise SynthesisInputError if ``plant`` is discrete-time (``dt`` is set).

    Parameters
    ----------
    plant : GeneralizedPlant or InterconnectedPlant
    routine : str
        Name of the refusing routine (put in the message).
    """
    dt = getattr(plant, "dt", None)
    if dt is not None:
        raise SynthesisInputError(
            f"{routine}: expected a continuous-time plant (dt=None), got a discrete plant "
            f"with dt={dt}; {routine} is written for continuous time only (design on a "
            f"continuous model, or check a discrete loop with hinf_norm / h2_norm, which "
            f"accept dt)", field="dt", expected=None, got=dt)


def _offsets(sizes: Sequence[int]) -> tuple[slice, ...]:
    out, k = [], 0
    for s in sizes:
        out.append(slice(k, k + s))
        k += s
    return tuple(out)


def _psd_sqrt_rows(G: np.ndarray, rtol: float = 1e-12) -> np.ndarray:
    """Return H with H'H = G for a symmetric PSD G, keeping only the nonzero rank."""
    G = 0.5 * (G + G.T)
    w, V = np.linalg.eigh(G)
    scale = max(float(np.max(np.abs(w))) if w.size else 0.0, 1e-300)
    keep = w > rtol * scale
    return (np.sqrt(w[keep])[:, None] * V[:, keep].T)


# ------------------------------------------------------------------ interconnected plant

class PartitionedSizes:
    """Sizes and per-station slices of a plant with ``A``, ``B``, ``C`` and
    ``partition`` = ((n_i, m_i, p_i), ...): shared by :class:`InterconnectedPlant` and
    :class:`~pssynth.synthesis.coupled.CoupledPlant`."""

    @property
    def N(self) -> int:
        """Number of subsystems."""
        return len(self.partition)

    @property
    def n(self) -> int:
        """Total number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Total number of inputs."""
        return self.B.shape[1]

    @property
    def q(self) -> int:
        """Total number of outputs."""
        return self.C.shape[0]

    @property
    def state_slices(self) -> tuple[slice, ...]:
        """Slice of the state vector belonging to each subsystem."""
        return _offsets([p[0] for p in self.partition])

    @property
    def input_slices(self) -> tuple[slice, ...]:
        """Slice of the input vector belonging to each subsystem."""
        return _offsets([p[1] for p in self.partition])

    @property
    def output_slices(self) -> tuple[slice, ...]:
        """Slice of the output vector belonging to each subsystem."""
        return _offsets([p[2] for p in self.partition])

    @property
    def A_D(self) -> np.ndarray:
        """Block-diagonal part bd(A_i) of A."""
        out = np.zeros_like(self.A)
        for s in self.state_slices:
            out[s, s] = self.A[s, s]
        return out

    @property
    def M(self) -> np.ndarray:
        """Interconnection matrix M = A - A_D (off-diagonal blocks only)."""
        return self.A - self.A_D

    def block(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the local matrices (A_i, B_i, C_i) of subsystem ``i``."""
        sx, su, sy = self.state_slices[i], self.input_slices[i], self.output_slices[i]
        return (np.array(self.A[sx, sx]), np.array(self.B[sx, su]),
                np.array(self.C[sy, sx]))


@dataclass(frozen=True, eq=False)
class InterconnectedPlant(PartitionedSizes):
    """A linear plant split into N subsystems with block-diagonal inputs and outputs.

    Parameters
    ----------
    A : (n, n) array_like
        The full state matrix, A = A_D + M (eqs. 3.6-3.9).
    B : (n, m) array_like
        Block-diagonal input matrix B_D = bd(B_i); entries outside the blocks must be 0.
    C : (q, n) array_like
        Block-diagonal output matrix C_D = bd(C_i); entries outside the blocks must be 0.
    partition : sequence of (n_i, m_i, q_i)
        Per subsystem: number of states, inputs and outputs.
    H : sequence of (h_i, n) arrays, optional
        The bounding matrices of eq. (5.2), h_i' h_i <= xi_i^2 x' H_i' H_i x.
        Default: H_i = [M_i1 ... M_iN], the i-th block row of M, so that xi_i >= 1
        certifies the nominal interconnected closed loop.
    state_names, input_names, output_names, subsystem_names : sequence of str, optional
        Names; defaults are ``x0, x1, ...``, ``u0, ...``, ``y0, ...``, ``S0, ...``.
    dt : float, optional
        Sampling time in s of a discrete-time plant (x[k+1] = A x[k] + ...); ``None``
        (default) for continuous time. The LMI designs refuse a discrete plant.

    Examples
    --------
    >>> import numpy as np
    >>> p = InterconnectedPlant(A=[[-1.0, 0.2], [0.3, -2.0]], B=np.eye(2), C=np.eye(2),
    ...                         partition=((1, 1, 1), (1, 1, 1)))
    >>> p.M
    array([[0. , 0.2],
           [0.3, 0. ]])
    >>> p.H_list()[0]
    array([[0. , 0.2]])
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    partition: tuple[tuple[int, int, int], ...]
    H: tuple[np.ndarray, ...] | None = None
    state_names: tuple[str, ...] = ()
    input_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    subsystem_names: tuple[str, ...] = ()
    dt: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "dt", check_dt(self.dt))
        try:
            part = tuple(tuple(int(v) for v in p) for p in self.partition)
        except (TypeError, ValueError):
            raise SynthesisInputError(
                f"partition: expected a sequence of (n_i, m_i, q_i) integer triples, "
                f"got {self.partition!r}", field="partition",
                expected="((n_i, m_i, q_i), ...)", got=self.partition) from None
        if len(part) == 0:
            raise SynthesisInputError("partition: expected at least one subsystem, got 0",
                                      field="partition", expected=">=1", got=0)
        for i, p in enumerate(part):
            if len(p) != 3 or min(p) < 0 or p[0] == 0:
                raise SynthesisInputError(
                    f"partition[{i}]: expected (n_i>0, m_i>=0, q_i>=0), got {p}",
                    field=f"partition[{i}]", expected="(n_i>0, m_i>=0, q_i>=0)", got=p)
        n = sum(p[0] for p in part)
        m = sum(p[1] for p in part)
        q = sum(p[2] for p in part)
        A = as_matrix("A", self.A, (n, n))
        B = as_matrix("B", self.B, (n, m))
        C = as_matrix("C", self.C, (q, n))
        sx = _offsets([p[0] for p in part])
        su = _offsets([p[1] for p in part])
        sy = _offsets([p[2] for p in part])
        for name, mat, rows, cols in (("B", B, sx, su), ("C", C, sy, sx)):
            mask = np.ones(mat.shape, dtype=bool)
            for r, c in zip(rows, cols):
                mask[r, c] = False
            if np.any(mat[mask] != 0.0):
                raise SynthesisInputError(
                    f"{name}: expected block-diagonal with blocks given by partition "
                    f"{part}, got nonzero off-block entries (max |.| = "
                    f"{np.max(np.abs(mat[mask])):.3g}); decentralized inputs/outputs only",
                    field=name, expected="block diagonal", got="off-block entries")
        object.__setattr__(self, "partition", part)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        if self.H is not None:
            if len(self.H) != len(part):
                raise SynthesisInputError(
                    f"H: expected {len(part)} matrices (one per subsystem), got "
                    f"{len(self.H)}", field="H", expected=len(part), got=len(self.H))
            H = tuple(as_matrix(f"H[{i}]", h, (None, n)) for i, h in enumerate(self.H))
            object.__setattr__(self, "H", H)
        object.__setattr__(self, "state_names",
                           _names("state_names", self.state_names, n, "x"))
        object.__setattr__(self, "input_names",
                           _names("input_names", self.input_names, m, "u"))
        object.__setattr__(self, "output_names",
                           _names("output_names", self.output_names, q, "y"))
        object.__setattr__(self, "subsystem_names",
                           _names("subsystem_names", self.subsystem_names, len(part), "S"))

    # matrices -----------------------------------------------------------------------
    @property
    def B_D(self) -> np.ndarray:
        """Block-diagonal input matrix bd(B_i) (equal to ``B``)."""
        return np.array(self.B)

    @property
    def C_D(self) -> np.ndarray:
        """Block-diagonal output matrix bd(C_i) (equal to ``C``)."""
        return np.array(self.C)

    def H_list(self) -> tuple[np.ndarray, ...]:
        """The bounding matrices H_i of eq. (5.2) (default: block rows of M)."""
        if self.H is not None:
            return tuple(np.array(h) for h in self.H)
        M = self.M
        return tuple(np.array(M[s, :]) for s in self.state_slices)

    def with_envelope(self, Ms: Sequence[np.ndarray]) -> "InterconnectedPlant":
        """Return a copy whose H_i bound a set of interconnection matrices.

        H_i is built so that H_i' H_i = sum_s M_i^(s)' M_i^(s), with M_i^(s) the i-th
        block row of M^(s) (off-diagonal blocks only), by an eigen square root. Then
        ||M_i^(s) x|| <= ||H_i x|| for every operating point s.

        Parameters
        ----------
        Ms : sequence of (n, n) array_like
            Interconnection (or full state) matrices at the operating points; their
            diagonal blocks are ignored.
        """
        if len(Ms) == 0:
            raise SynthesisInputError("Ms: expected at least one matrix, got none",
                                      field="Ms", expected=">=1", got=0)
        sl = self.state_slices
        grams = [np.zeros((self.n, self.n)) for _ in sl]
        for k, Mk in enumerate(Ms):
            Mk = np.array(as_matrix(f"Ms[{k}]", Mk, (self.n, self.n)))
            for s in sl:
                Mk[s, s] = 0.0
            for i, s in enumerate(sl):
                rows = Mk[s, :]
                grams[i] += rows.T @ rows
        H = tuple(_psd_sqrt_rows(G) for G in grams)
        return InterconnectedPlant(self.A, self.B, self.C, self.partition, H=H,
                                   state_names=self.state_names,
                                   input_names=self.input_names,
                                   output_names=self.output_names,
                                   subsystem_names=self.subsystem_names, dt=self.dt)


# --------------------------------------------------------------------- generalized plant

@dataclass(frozen=True, eq=False)
class GeneralizedPlant:
    """The standard generalized plant of eq. (4.9).

    ::

        x' = A x  + B1 w  + B2 u
        z  = C1 x + D11 w + D12 u
        y  = C2 x + D21 w + D22 u

    Parameters
    ----------
    A, B1, B2, C1, C2, D11, D12, D21, D22 : array_like
        State-space matrices; sizes n, nw, nu, nz, ny are taken from A, B1, B2, C1, C2.
        The D blocks may be given as ``None`` for zero.
    state_names, w_names, u_names, z_names, y_names : sequence of str, optional
        Signal names (defaults ``x0 ...``, ``w0 ...``, ``u0 ...``, ``z0 ...``, ``y0 ...``).
    partition : sequence of (n_i, m_i, p_i), optional
        For decentralized use: per subsystem, states, controls u and measurements y.
    dt : float, optional
        Sampling time in s of a discrete-time plant (x[k+1] = A x[k] + B1 w[k] +
        B2 u[k], ...); ``None`` (default) for continuous time. Routines written for
        continuous time refuse a discrete plant with a :class:`SynthesisInputError`
        naming the routine; :func:`~pssynth.synthesis.norms.hinf_norm` and
        :func:`~pssynth.synthesis.norms.h2_norm` accept ``dt``.

    Examples
    --------
    >>> g = GeneralizedPlant(A=[[-1.0]], B1=[[1.0]], B2=[[1.0]], C1=[[1.0], [0.0]],
    ...                      C2=[[1.0]], D12=[[0.0], [1.0]], D21=[[1.0]])
    >>> (g.n, g.nw, g.nu, g.nz, g.ny)
    (1, 1, 1, 2, 1)
    """

    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray | None = None
    D12: np.ndarray | None = None
    D21: np.ndarray | None = None
    D22: np.ndarray | None = None
    state_names: tuple[str, ...] = ()
    w_names: tuple[str, ...] = ()
    u_names: tuple[str, ...] = ()
    z_names: tuple[str, ...] = ()
    y_names: tuple[str, ...] = ()
    partition: tuple[tuple[int, int, int], ...] | None = None
    dt: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "dt", check_dt(self.dt))
        A = as_matrix("A", self.A)
        n = A.shape[0]
        if A.shape != (n, n):
            raise SynthesisInputError(f"A: expected a square matrix, got {A.shape}",
                                      field="A", expected=(n, n), got=A.shape)
        B1 = as_matrix("B1", self.B1, (n, None))
        B2 = as_matrix("B2", self.B2, (n, None))
        C1 = as_matrix("C1", self.C1, (None, n))
        C2 = as_matrix("C2", self.C2, (None, n))
        nw, nu, nz, ny = B1.shape[1], B2.shape[1], C1.shape[0], C2.shape[0]
        mats = {"A": A, "B1": B1, "B2": B2, "C1": C1, "C2": C2}
        for name, shp in (("D11", (nz, nw)), ("D12", (nz, nu)), ("D21", (ny, nw)),
                          ("D22", (ny, nu))):
            val = getattr(self, name)
            mats[name] = (as_matrix(name, np.zeros(shp)) if val is None
                          else as_matrix(name, val, shp))
        for k, v in mats.items():
            object.__setattr__(self, k, v)
        for fname, cnt, pre in (("state_names", n, "x"), ("w_names", nw, "w"),
                                ("u_names", nu, "u"), ("z_names", nz, "z"),
                                ("y_names", ny, "y")):
            object.__setattr__(self, fname, _names(fname, getattr(self, fname), cnt, pre))
        if self.partition is not None:
            try:
                part = tuple(tuple(int(v) for v in p) for p in self.partition)
            except (TypeError, ValueError):
                raise SynthesisInputError(
                    f"partition: expected (n_i, m_i, p_i) triples, got {self.partition!r}",
                    field="partition", expected="((n_i, m_i, p_i), ...)",
                    got=self.partition) from None
            tot = tuple(sum(p[k] for p in part) for k in range(3)) if part else (0, 0, 0)
            if any(len(p) != 3 or min(p) < 0 for p in part) or tot != (n, nu, ny):
                raise SynthesisInputError(
                    f"partition: expected triples summing to (n, nu, ny) = {(n, nu, ny)}, "
                    f"got {part} summing to {tot}", field="partition",
                    expected=(n, nu, ny), got=tot)
            object.__setattr__(self, "partition", part)

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def nw(self) -> int:
        """Number of disturbance inputs w."""
        return self.B1.shape[1]

    @property
    def nu(self) -> int:
        """Number of control inputs u."""
        return self.B2.shape[1]

    @property
    def nz(self) -> int:
        """Number of performance outputs z."""
        return self.C1.shape[0]

    @property
    def ny(self) -> int:
        """Number of measured outputs y."""
        return self.C2.shape[0]

    @property
    def B(self) -> np.ndarray:
        """[B1 B2]."""
        return np.hstack([self.B1, self.B2])

    @property
    def C(self) -> np.ndarray:
        """[C1; C2]."""
        return np.vstack([self.C1, self.C2])

    @property
    def D(self) -> np.ndarray:
        """[[D11, D12], [D21, D22]]."""
        return np.block([[self.D11, self.D12], [self.D21, self.D22]])

    def with_matrices(self, **changes) -> "GeneralizedPlant":
        """Return a copy with some matrices (or names) replaced."""
        kw = {k: getattr(self, k) for k in (
            "A", "B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22", "state_names",
            "w_names", "u_names", "z_names", "y_names", "partition", "dt")}
        kw.update(changes)
        return GeneralizedPlant(**kw)

    @classmethod
    def from_statespace(cls, sys, nw: int, nu: int, nz: int, ny: int, *,
                        partition=None) -> "GeneralizedPlant":
        """Split a ``control.StateSpace`` with inputs [w; u] and outputs [z; y].

        Parameters
        ----------
        sys : control.StateSpace
            System with ``nw + nu`` inputs and ``nz + ny`` outputs; a discrete one
            (``sys.dt > 0``) gives a plant with that ``dt`` (``dt=True``, an unspecified
            sampling time, is refused).
        nw, nu, nz, ny : int
            Channel sizes.
        partition : sequence of (n_i, m_i, p_i), optional
            Decentralized partition.
        """
        A, B, C, D = (np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C),
                      np.asarray(sys.D))
        if B.shape[1] != nw + nu:
            raise SynthesisInputError(
                f"sys: expected nw + nu = {nw + nu} inputs, got {B.shape[1]}",
                field="sys.B", expected=nw + nu, got=B.shape[1])
        if C.shape[0] != nz + ny:
            raise SynthesisInputError(
                f"sys: expected nz + ny = {nz + ny} outputs, got {C.shape[0]}",
                field="sys.C", expected=nz + ny, got=C.shape[0])
        sdt = getattr(sys, "dt", 0)
        if sdt is True:
            raise SynthesisInputError("sys: expected dt = 0 (continuous) or a sampling time "
                                      "> 0, got dt=True (unspecified)", field="sys.dt",
                                      expected="0 or > 0", got=sdt)
        dt = None if sdt in (0, None) else float(sdt)
        def names(attr, lo, hi, default):
            lab = list(getattr(sys, attr, []) or [])
            return tuple(lab[lo:hi]) if len(lab) >= hi else default
        return cls(A=A, B1=B[:, :nw], B2=B[:, nw:], C1=C[:nz, :], C2=C[nz:, :],
                   D11=D[:nz, :nw], D12=D[:nz, nw:], D21=D[nz:, :nw], D22=D[nz:, nw:],
                   state_names=names("state_labels", 0, A.shape[0], ()),
                   w_names=names("input_labels", 0, nw, ()),
                   u_names=names("input_labels", nw, nw + nu, ()),
                   z_names=names("output_labels", 0, nz, ()),
                   y_names=names("output_labels", nz, nz + ny, ()),
                   partition=partition, dt=dt)

    def to_statespace(self):
        """Return a ``control.StateSpace`` with inputs [w; u] and outputs [z; y]."""
        import control
        return control.ss(self.A, self.B, self.C, self.D,
                          states=list(self.state_names),
                          inputs=list(self.w_names + self.u_names),
                          outputs=list(self.z_names + self.y_names),
                          dt=0 if self.dt is None else self.dt)


def check_scenario_set(plants, cls, *, name: str = "plants", signature=None,
                       what: str = "partition") -> list:
    """Validate the scenario plants of a multi-model design and return them as a list.

    Every plant must be a ``cls`` and have the ``signature`` (default: the partition)
    of the first one: one decentralized structure for every scenario.

    Raises
    ------
    SynthesisInputError
        An empty set, a plant of another type, or another structure (naming the index).
    """
    plants = list(plants)
    if not plants:
        raise SynthesisInputError(f"{name}: expected at least one {cls.__name__}, got an "
                                  "empty list", field=name, expected=">= 1", got=0)
    sig = signature or (lambda p: tuple(p.partition or ()))
    for s, p in enumerate(plants):
        if not isinstance(p, cls):
            raise SynthesisInputError(
                f"{name}[{s}]: expected a {cls.__name__}, got {type(p).__name__}",
                field=f"{name}[{s}]", expected=cls.__name__, got=type(p).__name__)
        if sig(p) != sig(plants[0]):
            raise SynthesisInputError(
                f"{name}[{s}]: expected the {what} of {name}[0] {sig(plants[0])}, got "
                f"{sig(p)} (one decentralized structure for every scenario)",
                field=f"{name}[{s}]", expected=sig(plants[0]), got=sig(p))
    return plants


def scenario_labels(labels, n: int) -> list[str]:
    """The scenario names of a multi-model design (default ``"scenario 0"``, ...)."""
    out = list(labels) if labels is not None else [f"scenario {s}" for s in range(n)]
    if len(out) != n:
        raise SynthesisInputError(f"labels: expected {n} names, got {len(out)}",
                                  field="labels", expected=n, got=len(out))
    return out

