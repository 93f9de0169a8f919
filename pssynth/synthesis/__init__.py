"""LMI/BMI and Riccati synthesis on plain LTI data (a structured / decentralized
H-infinity library). Never imports pssynth.powersys or pssynth.assess.

The package is split in two: ``pssynth.synthesis.algorithms`` holds the algorithms,
one module per algorithm of the dissertation, named by its number, plus its multi-model
twin and the new tuner; the top level holds the building blocks they are made of.

Algorithms (every one takes a plain plant; see ``docs/synthesis_library.md`` for a
runnable example of each), modules of ``pssynth.synthesis.algorithms``:

=====================  =======================  =======================  ========================
Algorithm              Function                 Module                   Dissertation
=====================  =======================  =======================  ========================
I                      static_output_feedback   algorithm1_static        Sec. 5.2, eqs. 5.1-5.20
II + III               dynamic_output_feedback  algorithm2_3_dynamic     Sec. 5.3, eqs. 5.26-5.49
IV + V                 structured_h2hinf        algorithm4_5_structured  Sec. 5.4, eqs. 5.53-5.78
VI                     homotopy_hinf            algorithm6_homotopy      Sec. 5.5, eqs. 5.79-5.91
multi-scenario tuning  tune_decentralized       tuner                    - (the ``tune`` method)
=====================  =======================  =======================  ========================

Each ``algorithmN_<name>`` has a multi-model twin ``algorithmN_<name>_multi`` (one
decentralized controller for several scenario plants: ``static_output_feedback_multi``,
``dynamic_output_feedback_multi``, ``structured_h2hinf_multi``, ``homotopy_hinf_multi``).
Two private helpers used by algorithms only live beside them: ``_decentral`` (the
station-by-station bookkeeping of I-III) and ``_descent`` (the shared BFGS descent);
``tuner_hinf`` is the tuner's H-inf term (the norm of a performance channel and its
exact gradient in the local parameters).

Building blocks, modules of ``pssynth.synthesis``:

- ``plant`` (plant types), ``results`` (results and controllers), ``structure`` (fixed
  controller structures of IV + V), ``norms`` (H-inf / H2 norms, spectral abscissa,
  damping), ``certify`` (the independent certificates), ``testing`` (random plants with
  a known decentralized stabiliser);
- ``lmi`` (the one cvxpy LMI layer: named LMIs, solvers, the strictness margin),
  ``_smalllmi`` and ``_blocklmi`` (the package's barrier method for LMIs with few
  variables and for Algorithm I's block-structured LMI), ``_closedloop`` (static-gain
  closed loops and the bounded-real-lemma steps shared by IV-VI);
- the centralized designs that several algorithms start from or compare with:

=====================  =======================  =======================  ===========================
Design                 Function                 Module                   Dissertation
=====================  =======================  =======================  ===========================
H-inf state feedback   hinf_state_feedback      hinf                     Lemma 4.2, eqs. 4.12-4.15
H2 state feedback      h2_state_feedback        hinf                     eqs. 5.69-5.74
H-inf output feedback  hinf_output_feedback     hinf                     Theorem 4.2, eqs. 4.16-4.31
 (discrete plant)      (same function)          hinf_discrete            discrete form of 4.16-4.31
Riccati H-inf          hinfsyn_riccati          hinf                     Chapter 4 reference
Riccati gamma*         riccati_optimum          riccati                  Chapter 4 reference
=====================  =======================  =======================  ===========================

Margins (one vocabulary; the constants live in :mod:`pssynth.synthesis.lmi`):

- ``margin`` (Algorithms I-V, the full-order LMI designs): the strictness of an LMI
  handed to the SDP solver, "X < 0" imposed as "X <= -margin I". Its default is
  ``lmi.DEFAULT_MARGIN`` (1e-7, 10x Clarabel's tolerances) where the certificate does
  not rest on the LMI's value (full-order H-inf / H2, IV + V: independent norms and a
  bounded-real P from the Riccati equation, required to hold with ``margin`` too), and
  ``lmi.CERTIFIED_LMI_MARGIN`` (1e-6) in I-III, whose certificate is the LMI itself
  re-evaluated in numpy at a tenth of the margin (still 10x the solver's tolerance);
- ``brl_margin`` (Algorithm VI and its multi-model form): the least margin
  -max eig Phi(K, P~) of the bounded-real inequality, imposed by the package's own
  barrier K-step and checked in numpy on a Riccati certificate; no SDP solver is
  involved, so it is ``lmi.BRL_MARGIN`` (1e-9);
- ``Certificate.margin``: the threshold the certificate applied (margin / 10 in I-III).

Containers and checks:

- plants: :class:`InterconnectedPlant`, :class:`GeneralizedPlant` (optional sampling
  time ``dt``: the norms, :func:`certify`, the Riccati route (SB10DD) and
  :func:`hinf_output_feedback` (discrete projected LMIs) take a discrete plant; the
  decentralized algorithms refuse it, naming themselves), :class:`CoupledPlant`
  (off-block B and C for Algorithms I and II-III, ``CoupledPlant.from_generalized``)
- results: :class:`SynthesisResult`, :class:`Certificate`, :class:`StateSpaceController`,
  :class:`DecentralizedController`
- fixed structures for IV + V: :func:`lead_lag`, :func:`lead_lag2`, :func:`pid`,
  :func:`static_gain`, :class:`LocalStructure`, :class:`FixedStructure`
- options (frozen dataclasses; every field is also accepted by name):
  :class:`StructuredOptions` (IV + V), :class:`HomotopyOptions` (VI, and its
  multi-scenario form), :class:`DynamicOptions` (II + III), :class:`TuneOptions` (the
  tuner), :class:`LMIOptions` (the
  full-order LMI designs)
- checks: :func:`certify`, :func:`closed_loop`, :func:`achieved_xi`,
  :func:`decentralized_fixed_modes` (Wang-Davison: the eigenvalues no decentralized
  controller moves; Algorithms I-III refuse a plant with one in Re >= 0)
- norms (continuous and discrete): :func:`hinf_norm`, :func:`h2_norm`,
  :func:`spectral_abscissa`, :func:`least_damping`
"""

from pssynth.synthesis.algorithms.algorithm1_static import static_output_feedback
from pssynth.synthesis.algorithms.algorithm2_3_dynamic import (
    DynamicOptions, dynamic_output_feedback)
from pssynth.synthesis.algorithms.algorithm4_5_structured import (
    StructuredOptions, structured_h2hinf)
from pssynth.synthesis.algorithms.algorithm6_homotopy import HomotopyOptions, homotopy_hinf
from pssynth.synthesis.algorithms.tuner import TuneOptions, tune_decentralized
from pssynth.synthesis.certify import achieved_xi, certify, closed_loop
from pssynth.synthesis.fixed_modes import decentralized_fixed_modes
from pssynth.synthesis.hinf import (LMIOptions, h2_state_feedback, hinf_optimum_riccati,
                                    hinf_output_feedback, hinf_state_feedback,
                                    hinfsyn_riccati)
from pssynth.synthesis.norms import h2_norm, hinf_norm, least_damping, spectral_abscissa
from pssynth.synthesis.coupled import CoupledPlant
from pssynth.synthesis.plant import GeneralizedPlant, InterconnectedPlant
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult)
from pssynth.synthesis.riccati import riccati_optimum
from pssynth.synthesis.structure import (FixedStructure, LocalStructure, lead_lag,
                                         lead_lag2, pid, static_gain)

__all__ = ["InterconnectedPlant", "GeneralizedPlant", "CoupledPlant", "SynthesisResult",
           "Certificate",
           "StateSpaceController", "DecentralizedController",
           "static_output_feedback", "dynamic_output_feedback", "structured_h2hinf",
           "homotopy_hinf", "HomotopyOptions", "StructuredOptions", "tune_decentralized",
           "TuneOptions", "LMIOptions", "DynamicOptions",
           "hinf_state_feedback", "h2_state_feedback", "hinf_output_feedback",
           "hinfsyn_riccati", "hinf_optimum_riccati", "riccati_optimum",
           "LocalStructure", "FixedStructure", "lead_lag", "lead_lag2", "pid",
           "static_gain", "certify", "closed_loop", "achieved_xi",
           "decentralized_fixed_modes", "hinf_norm",
           "h2_norm", "spectral_abscissa", "least_damping"]
