"""Named variants of the built-in cases that need the dynamic models to be defined.

``two-area-weak`` — the dissertation's Section 5.3.3 system, in which "some of the
parameters of the regulator of the exciters" are changed so that the open-loop
inter-area mode is weakly damped (the changed values are not given there).

What was changed, and why
-------------------------
On every DC1A regulator of the ``two-area`` case:

==========  =========  ==========  =====================================================
parameter   two-area   weak        role
==========  =========  ==========  =====================================================
``ta_s``    0.89 s     0.02 s      regulator time constant: a fast (thyristor-like) one
``ka``      187        1000        regulator gain
``kf``      0.05       0.005       rate-feedback gain (the exciter's own stabilizer)
==========  =========  ==========  =====================================================

Measured with :func:`pssynth.powersys.linearize` (dense eigenvalues, base load flow,
angles relative to G1):

- ``two-area``: inter-area mode 1.23 Hz, damping ratio 7.3 %; local modes 1.655 Hz and
  1.659 Hz, 8.5 %.
- ``two-area-weak``: inter-area mode 1.09 Hz, damping ratio 3.3 %; local modes
  1.61–1.62 Hz, 8.9 %.

A fast regulator alone (TA = 0.02 s with KA = 187 and KF = 0.05) barely moves the
inter-area damping (7.3 % → 6.9 %): with TE = 1.15 s and the rate feedback, the transient
gain of the excitation system is limited to about TF/KF ≈ 12, whatever KA and TA. The
lever is that transient gain: a high KA with a ten times smaller rate feedback, i.e. a
high-gain fast excitation system, the situation in which AVRs reduce the damping of
electromechanical modes. The damping is sensitive to KF in this range (KF = 0.004 makes
the mode unstable, KF = 0.006 gives about 5 %); every other mode stays well damped.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from pssynth.cases import _two_area, register

if TYPE_CHECKING:   # imported where used: registering the variant reads no case module
    from pssynth.powersys.case import Case

#: The regulator parameters of the ``two-area-weak`` variant (every DC1A exciter).
WEAK_REGULATOR: dict[str, float] = {"ta_s": 0.02, "ka": 1000.0, "kf": 0.005}


def two_area_weak() -> Case:
    """The two-area case with fast, high-gain exciter regulators (module docstring)."""
    from pssynth.powersys.case import Device

    base = _two_area()
    gens = tuple(
        replace(g, exciter=Device("exciter", g.exciter.model,
                                  {**dict(g.exciter.params), **WEAK_REGULATOR},
                                  label=f"{g.name}.exciter"))
        for g in base.generators)
    changes = ", ".join(f"{k} = {v:g}" for k, v in WEAK_REGULATOR.items())
    return replace(
        base, name="two-area-weak", generators=gens,
        description=(base.description + "; weakly damped inter-area mode (dissertation "
                     f"Sec. 5.3.3): every DC1A regulator changed to {changes} "
                     "(was ta_s = 0.89, ka = 187, kf = 0.05); inter-area mode about "
                     "1.09 Hz with 3.3 % damping"),
        study=replace(base.study, notes=base.study.notes + " Variant two-area-weak: "
                      f"DC1A regulators {changes} (see pssynth.cases.variants)."))


register("two-area-weak", two_area_weak,
         "two-area with fast high-gain exciter regulators: weakly damped inter-area mode")
