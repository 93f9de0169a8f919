"""The slow modes of a case without PSS and with each design (base-point linearization).

The least-damping figure of the verdict reads the 0.05–4 Hz oscillatory modes; a design
can also move, or add, modes slower than the electromechanical swings (the governors',
the common-frequency mode, the field fluxes', the PSS washouts'), which show in a
response as a slow excursion over tens of seconds. :func:`slow_mode_table` lists them:

- the *slow* modes of a linearization are those below :data:`SLOW_HZ` (the real ones
  included) whose decay is slower than :data:`MIN_TIME_CONSTANT_S` (|Re λ| at most
  1/0.5 s; the fast real modes of the exciters and fluxes are left out), the rigid-angle
  zero mode excluded; an unstable slow mode is always one;
- each slow mode without PSS is followed into the closed loop of each design: the mode of
  the design's linearization whose participation factors overlap most with it (the sum
  over the open loop's states of the smaller of the two factors, the design's renormalised
  over those states), less a penalty for the distance of the eigenvalues (half the
  distance relative to |λ|, at most 0.5); one design mode per open-loop mode, assigned by
  :func:`scipy.optimize.linear_sum_assignment`;
- a design *moves* a mode when its eigenvalue shifts by more than
  max(0.02 1/s, 5 % of |λ|); a design's slow modes that follow none of the open loop's
  are *added* by it (typically its washout and lead-lag states).

Each mode is named by the states that take most of its participation: ``governor``
(``*.gov.*``), ``PSS`` (``*.pss.*``), ``exciter`` (``*.exc.*``), ``rotor speed`` /
``rotor angle`` (``omega``, ``delta``) or ``field flux`` (the other machine states).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

#: Modes below this frequency (Hz; real modes included) are slow.
SLOW_HZ = 0.2
#: A slow mode decays no faster than this time constant (s).
MIN_TIME_CONSTANT_S = 0.5
#: A design moves a mode when its eigenvalue shifts by more than
#: max(MOVE_ABS, MOVE_REL·|λ|) (1/s).
MOVE_ABS = 0.02
MOVE_REL = 0.05


def state_family(name: str) -> str:
    """The device a state belongs to: ``governor``, ``PSS``, ``exciter``, ``rotor speed``,
    ``rotor angle`` or ``field flux``."""
    parts = name.split(".")
    dev = parts[1] if len(parts) > 2 else None
    if dev == "gov":
        return "governor"
    if dev == "pss":
        return "PSS"
    if dev == "exc":
        return "exciter"
    last = parts[-1]
    if last == "omega":
        return "rotor speed"
    if last == "delta":
        return "rotor angle"
    return "field flux"


def mode_family(m, i: int) -> str:
    """The device family with the largest share of mode ``i``'s participation."""
    share: dict[str, float] = {}
    for s, p in zip(m.state_names, m.participation[:, i]):
        f = state_family(s)
        share[f] = share.get(f, 0.0) + float(p)
    return max(share, key=share.get)


def slow_indices(m) -> list[int]:
    """Indices of the slow modes of a :class:`~pssynth.powersys.modal.ModalResult` (one
    per conjugate pair; module notes)."""
    lam = m.eigenvalues
    return [i for i in range(len(lam)) if lam[i].imag >= 0 and m.kind[i] != "zero"
            and m.f_hz[i] < SLOW_HZ
            and (lam[i].real >= 0 or -lam[i].real <= 1.0 / MIN_TIME_CONSTANT_S)]


def _overlap(m0, i: int, m1, j: int) -> float:
    """Participation overlap of mode ``i`` of ``m0`` and mode ``j`` of ``m1``: the sum over
    the states of ``m0`` of the smaller factor, ``m1``'s factors renormalised over those
    states (the states a design adds do not dilute it)."""
    idx1 = {s: k for k, s in enumerate(m1.state_names)}
    k0 = [k for k, s in enumerate(m0.state_names) if s in idx1]
    if not k0:
        return 0.0
    p0 = np.asarray(m0.participation[k0, i], dtype=float)
    p1 = np.asarray(m1.participation[[idx1[m0.state_names[k]] for k in k0], j], dtype=float)
    tot = float(p1.sum())
    return float(np.minimum(p0, p1 / tot).sum()) if tot > 0 else 0.0


def _match_score(m0, i: int, m1, j: int) -> float:
    """Overlap less a penalty for the distance of the eigenvalues (relative to |λ|)."""
    l0, l1 = complex(m0.eigenvalues[i]), complex(m1.eigenvalues[j])
    return _overlap(m0, i, m1, j) - 0.5 * min(1.0, abs(l1 - l0) / max(abs(l0), 0.1))


def describe(lam: complex) -> str:
    """A mode in words: ``0.113 Hz, ζ 9.4 %`` or ``real, τ 1.02 s`` (``unstable`` when
    Re λ ≥ 0)."""
    lam = complex(lam)
    if lam.real >= 0:
        return (f"unstable, {abs(lam.imag) / (2 * np.pi):.3f} Hz" if lam.imag
                else f"unstable, real {lam.real:+.3g} 1/s")
    if abs(lam.imag) > 1e-9:
        z = -lam.real / abs(lam)
        return f"{abs(lam.imag) / (2 * np.pi):.3f} Hz, ζ {100 * z:.1f} %"
    return f"real, τ {-1.0 / lam.real:.2f} s"


def slow_mode_table(modes: Mapping[str, Any], reference: str) -> dict[str, Any]:
    """The slow modes of ``modes[reference]`` (no PSS) followed into every other entry.

    Parameters
    ----------
    modes : mapping name → ModalResult
        The base-point modal analyses, the reference (no PSS) among them.
    reference : str

    Returns
    -------
    dict
        ``rows``: one per slow mode of the reference, ``{"family", "reference":
        eigenvalue, "designs": {name: {"eigenvalue", "moved", "slow"}}}`` (``slow``:
        whether the followed mode is still slow); ``added``: ``{name: [eigenvalues of
        the design's slow modes that follow none of the reference's]}`` with their
        families in ``added_families``; ``moved``: ``{name: [row indices]}``.
    """
    from scipy.optimize import linear_sum_assignment

    m0 = modes[reference]
    s0 = slow_indices(m0)
    rows = [{"family": mode_family(m0, i), "reference": complex(m0.eigenvalues[i]),
             "designs": {}} for i in s0]
    added: dict[str, list[complex]] = {}
    added_fam: dict[str, list[str]] = {}
    moved: dict[str, list[int]] = {}
    for name, m1 in modes.items():
        if name == reference:
            continue
        cand = [j for j in range(len(m1.eigenvalues)) if m1.eigenvalues[j].imag >= 0
                and m1.kind[j] != "zero"]
        taken: set[int] = set()
        if s0 and cand:
            w = np.array([[_match_score(m0, i, m1, j) for j in cand] for i in s0])
            ri, ci = linear_sum_assignment(-w)
            slow1 = set(slow_indices(m1))
            for r, c in zip(ri, ci):
                j = cand[c]
                taken.add(j)
                lam0, lam1 = rows[r]["reference"], complex(m1.eigenvalues[j])
                mv = abs(lam1 - lam0) > max(MOVE_ABS, MOVE_REL * abs(lam0))
                rows[r]["designs"][name] = {"eigenvalue": lam1, "moved": bool(mv),
                                            "slow": j in slow1}
                if mv:
                    moved.setdefault(name, []).append(int(r))
        new = [j for j in slow_indices(m1) if j not in taken]
        added[name] = [complex(m1.eigenvalues[j]) for j in new]
        added_fam[name] = [mode_family(m1, j) for j in new]
    return {"rows": rows, "added": added, "added_families": added_fam, "moved": moved}


def worse(lam0: complex, lam1: complex) -> bool:
    """Whether ``lam1`` is a worse slow mode than ``lam0``: unstable, less damped (by
    more than one point of ζ) or, both real, slower by more than 20 %."""
    lam0, lam1 = complex(lam0), complex(lam1)
    if lam1.real >= 0:
        return True
    if _zeta(lam1) < _zeta(lam0) - 0.01:
        return True
    both_real = abs(lam0.imag) <= 1e-9 and abs(lam1.imag) <= 1e-9
    return both_real and lam0.real < 0 and -1.0 / lam1.real > 1.2 * (-1.0 / lam0.real)


def _zeta(lam: complex) -> float:
    lam = complex(lam)
    return -lam.real / abs(lam) if abs(lam.imag) > 1e-9 else 1.0


def slow_mode_words(tab: Mapping[str, Any], concern: float | None = None) -> list[str]:
    """Sentences: which design moves which slow mode (worse first: less damped, slower
    or unstable), and the oscillatory or unstable slow modes it adds.

    ``concern`` (a damping ratio) keeps only what matters at a glance: the moves to a
    worse mode whose damping ratio is below it (or unstable) and the added modes below it.
    """
    out = []
    rows = tab["rows"]

    def shown(lam):
        return concern is None or complex(lam).real >= 0 or _zeta(lam) < concern

    for name, rs in tab["moved"].items():
        bad = [r for r in rs if worse(rows[r]["reference"],
                                      rows[r]["designs"][name]["eigenvalue"])]
        good = [r for r in rs if r not in bad]
        bad = [r for r in bad if shown(rows[r]["designs"][name]["eigenvalue"])]

        def txt(r):
            return (f"the {rows[r]['family']} mode from {describe(rows[r]['reference'])} "
                    f"to {describe(rows[r]['designs'][name]['eigenvalue'])}")

        if bad:
            out.append(f"{name} moves, to less damped or slower, "
                       f"{'; '.join(txt(r) for r in bad)}.")
        if good and concern is None:
            out.append(f"{name} moves, to better damped or faster, "
                       f"{'; '.join(txt(r) for r in good)}.")
    for name, lams in tab["added"].items():
        osc = [(lam, f) for lam, f in zip(lams, tab["added_families"][name])
               if (abs(lam.imag) > 1e-9 or lam.real >= 0) and shown(lam)]
        if osc:
            out.append(f"{name} adds " + "; ".join(f"a {f} mode at {describe(lam)}"
                                                   for lam, f in osc) + ".")
    if not out:
        out.append("No design moves a slow mode or adds an oscillatory or unstable one."
                   if concern is None else
                   f"No design moves a slow mode below ζ {100 * concern:g} % or adds one.")
    return out
