"""The kernel protocol shared by the device families.

A *kernel* is the set of equations of one device model, written once for all devices of
that model: every function takes a mapping of local variable names to arrays (one entry
per device) and a mapping of parameter names to arrays, and returns arrays. Kernels
never hold state and never see global indices; the assembly (:mod:`pssynth.powersys.dae`)
gathers their variables from the global vector and scatters their equations back.

Every own equation is written in *time-constant form*

    T · dz/dt = r(z, ...)

with one equation per own variable z; a device whose time constant ``T`` is 0 turns that
variable into an algebraic one (0 = r). This is how a DC1A with TR = 0 or a lead-lag with
TB = 0 lose their state without a second code path.

External equations (``ext``) are contributions added to equations owned by somebody
else, e.g. a machine's current injection into its bus's current balance.

For speed the simulator evaluates a residual split into two parts (the full
:meth:`Kernel.residual` stays the definition): the terms that are linear in the
variables with coefficients fixed by the parameters (:meth:`Kernel.linear`, assembled
once into one sparse matrix with the network rows), and the nonlinear remainder
(:meth:`Kernel.residual_nonlinear`, only for the equations that have one). The
constant terms are whatever is left, found once when the model is assembled, and the
split is checked against :meth:`Kernel.residual` there. The default split puts
everything in the remainder. A kernel may also write its remainder as a sum of products
of its variables and a few auxiliary quantities (:meth:`Kernel.bilinear`, e.g.
−on·(Vr·sin δ − Vi·cos δ) for a stator row): the simulator then forms the products of all
devices of all models in one operation, which for the small arrays of stabilizer studies
costs far less than the many numpy calls of the kernels' own expressions.

The Jacobian is split the same way: the linear coefficients are its constant part,
assembled once per model, and :meth:`Kernel.jacobian_nonlinear` gives the partials of the
remainder, the only entries recomputed when the simulator refreshes its Jacobian (checked
against :meth:`Kernel.jacobian` when the model is assembled).
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

Arrays = Mapping[str, np.ndarray]


class Kernel:
    """Base class of device kernels (pure functions of arrays).

    Attributes
    ----------
    model : str
        ``"<family>.<model>"``, e.g. ``"machine.fifth_order"``.
    own : tuple of str
        Variables the device owns; equation k of :meth:`residual` defines ``own[k]``.
    ports : tuple of str
        Variables the device reads but does not own (bus voltages, other devices'
        outputs, inputs).
    ext : tuple of str
        External equations the device contributes to (added after ``own``).
    """

    model: str = ""
    own: tuple[str, ...] = ()
    ports: tuple[str, ...] = ()
    ext: tuple[str, ...] = ()

    @property
    def variables(self) -> tuple[str, ...]:
        return self.own + self.ports

    @property
    def equations(self) -> tuple[str, ...]:
        return self.own + self.ext

    def time_constants(self, p: Arrays) -> dict[str, np.ndarray]:
        """Time constant (s) of each own equation; 0 makes it algebraic."""
        raise NotImplementedError

    def residual(self, v: Arrays, p: Arrays) -> list[np.ndarray]:
        """Right-hand sides r of ``own + ext`` in that order (arrays over devices)."""
        raise NotImplementedError

    def jacobian(self, v: Arrays, p: Arrays) -> dict[tuple[str, str], np.ndarray]:
        """Analytic partial derivatives ``{(equation, variable): array}``.

        The set of keys must not depend on the values (the sparsity pattern is fixed
        when the model is assembled).
        """
        raise NotImplementedError

    def limits(self, p: Arrays) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Non-windup limits ``{own variable: (lower, upper)}`` (arrays over devices)."""
        return {}

    def linear(self, p: Arrays, probe: Arrays) -> dict[tuple[str, str], np.ndarray]:
        """Coefficients ``{(equation, variable): array}`` of the terms of :meth:`residual`
        that are linear in the variables, with coefficients fixed by the parameters.

        ``probe`` is any point (the Jacobian's constant partials may be read there). The
        default is no linear part.
        """
        return {}

    def nonlinear_equations(self, p: Arrays) -> tuple[str, ...]:
        """Equations of ``own + ext`` with a nonlinear remainder for these parameters, in
        the order of :meth:`residual_nonlinear` (default: all of them, i.e. no split)."""
        return self.equations

    def prepare(self, p: Arrays) -> Arrays:
        """Parameters as :meth:`residual_nonlinear` takes them (derived constants computed
        once per assembled model; default: ``p`` itself)."""
        return p

    def residual_nonlinear(self, v: Arrays, q: Arrays) -> list[np.ndarray]:
        """What :meth:`residual` adds to the :meth:`linear` terms, up to constants, for the
        equations :meth:`nonlinear_equations` in that order; ``q`` is :meth:`prepare`'s
        output (default: the whole residual)."""
        return self.residual(v, q)

    def residual_nonlinear_stacked(self, W: np.ndarray, q: Arrays):
        """:meth:`residual_nonlinear` with the variables as the rows of one array ``W``
        (``variables`` order × devices), as the simulator gathers them; returns arrays
        whose rows, flattened in order, are the remainders (a kernel may override this
        to compute several rows in one numpy operation)."""
        return self.residual_nonlinear(dict(zip(self.variables, W)), q)

    def bilinear(self, q: Arrays):
        """The remainders as sums of products, or None (then :meth:`residual_nonlinear_stacked`
        gives them).

        Returns ``(aux, terms)``: ``aux`` names the auxiliary quantities that
        :meth:`auxiliaries` computes (e.g. sin δ), and every term
        ``(equation, coefficient, a, b)`` adds ``coefficient·a·b`` to the remainder of
        ``equation``, with ``a``, ``b`` a variable name, ``"@" + aux name`` or None (1).
        The simulator then forms all products of all devices in one operation.
        """
        return None

    def auxiliaries(self, W: np.ndarray, q: Arrays) -> list[np.ndarray]:
        """The auxiliary quantities of :meth:`bilinear` (rows in its order) from the stacked
        variables."""
        raise NotImplementedError

    def jacobian_nonlinear(self, v: Arrays, q: Arrays) -> dict[tuple[str, str], np.ndarray]:
        """Partials ``{(equation, variable): array}`` of :meth:`residual_nonlinear` (so that
        :meth:`jacobian` = :meth:`linear` + these); ``q`` is :meth:`prepare`'s output.

        The default is :meth:`jacobian` itself, right for kernels without a
        :meth:`linear` part (the assembly subtracts the linear coefficients otherwise).
        """
        return self.jacobian(v, q)

    def constant_partials(self, p: Arrays, probe: Arrays, keys) -> dict[tuple[str, str],
                                                                        np.ndarray]:
        """The Jacobian's entries ``keys`` at ``probe`` (partials that are constant)."""
        jac = self.jacobian(probe, p)
        return {k: jac[k] for k in keys if k in jac}


class LinearKernel(Kernel):
    """A kernel whose residual is linear in its variables (the governors): its whole
    Jacobian is the :meth:`linear` part and no equation has a nonlinear remainder."""

    def linear(self, p: Arrays, probe: Arrays) -> dict[tuple[str, str], np.ndarray]:
        return self.constant_partials(p, probe, self.jacobian(probe, p))

    def nonlinear_equations(self, p: Arrays) -> tuple[str, ...]:
        return ()


def stack_rows(rows) -> dict[str, np.ndarray]:
    """``{parameter: array over devices}`` from one parameter mapping per device (the
    keys of the first)."""
    rows = [dict(r) for r in rows]
    return {k: np.array([r[k] for r in rows], dtype=float) for k in rows[0]}


class JacobianBuilder:
    """Collects ``{(eq, var): value}``, summing repeated keys (for chain rules)."""

    def __init__(self) -> None:
        self.entries: dict[tuple[str, str], np.ndarray] = {}

    def add(self, eq: str, var: str, value) -> None:
        key = (eq, var)
        if key in self.entries:
            self.entries[key] = self.entries[key] + value
        else:
            self.entries[key] = value

    def add_row(self, eq: str, derivs: Mapping[str, np.ndarray], scale=1.0) -> None:
        for var, val in derivs.items():
            self.add(eq, var, scale * val)


def lead_ratio(t_lead: np.ndarray, t_lag: np.ndarray) -> np.ndarray:
    """T_lead / T_lag of a lead-lag (1 + sT_lead)/(1 + sT_lag); 0 when T_lag = 0.

    With T_lag = 0 the block's state becomes algebraic (equal to its input), so the
    output equals the input whatever the ratio.
    """
    t_lag = np.asarray(t_lag, dtype=float)
    safe = np.where(t_lag > 0.0, t_lag, 1.0)
    return np.where(t_lag > 0.0, np.asarray(t_lead, dtype=float) / safe, 0.0)
