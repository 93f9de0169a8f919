"""LMI/BMI and Riccati synthesis on plain LTI data (a structured / decentralized
H-infinity library). Never imports pssynth.powersys or pssynth.assess.

Algorithms (every one takes a plain plant; see ``docs/synthesis_library.md`` for a
runnable example of each):

=====================  =======================  ============================  ===========================
Algorithm              Function                 Module                        Dissertation
=====================  =======================  ============================  ===========================
I                      static_output_feedback   pssynth.synthesis.static_of   Sec. 5.2, eqs. 5.1-5.20
II + III               dynamic_output_feedback  pssynth.synthesis.dynamic_of  Sec. 5.3, eqs. 5.26-5.49
IV + V                 structured_h2hinf        pssynth.synthesis.structured  Sec. 5.4, eqs. 5.53-5.78
VI                     homotopy_hinf            pssynth.synthesis.homotopy    Sec. 5.5, eqs. 5.79-5.91
multi-scenario tuning  tune_decentralized       pssynth.synthesis.tuning      - (the ``tune`` method)
H-inf state feedback   hinf_state_feedback      pssynth.synthesis.hinf        Lemma 4.2, eqs. 4.12-4.15
H2 state feedback      h2_state_feedback        pssynth.synthesis.hinf        eqs. 5.69-5.74
H-inf output feedback  hinf_output_feedback     pssynth.synthesis.hinf        Theorem 4.2, eqs. 4.16-4.31
Riccati H-inf          hinfsyn_riccati          pssynth.synthesis.hinf        Chapter 4 reference
Riccati gamma*         riccati_optimum          pssynth.synthesis.riccati     Chapter 4 reference
=====================  =======================  ============================  ===========================

Containers and checks:

- plants: :class:`InterconnectedPlant`, :class:`GeneralizedPlant` (optional sampling
  time ``dt``; the design routines refuse a discrete plant, naming themselves)
- results: :class:`SynthesisResult`, :class:`Certificate`, :class:`StateSpaceController`,
  :class:`DecentralizedController`
- fixed structures for IV + V: :func:`lead_lag`, :func:`lead_lag2`, :func:`pid`,
  :func:`static_gain`, :class:`LocalStructure`, :class:`FixedStructure`
- options (frozen dataclasses; every field is also accepted by name):
  :class:`StructuredOptions` (IV + V), :class:`HomotopyOptions` (VI, and its
  multi-scenario form), :class:`DynamicOptions` (II + III), :class:`TuneOptions` (the
  tuner), :class:`LMIOptions` (the
  full-order LMI designs)
- checks: :func:`certify`, :func:`closed_loop`, :func:`achieved_xi`
- norms (continuous and discrete): :func:`hinf_norm`, :func:`h2_norm`,
  :func:`spectral_abscissa`, :func:`least_damping`
"""

from pssynth.synthesis.certify import achieved_xi, certify, closed_loop
from pssynth.synthesis.dynamic_of import DynamicOptions, dynamic_output_feedback
from pssynth.synthesis.hinf import (LMIOptions, h2_state_feedback, hinf_optimum_riccati,
                                    hinf_output_feedback, hinf_state_feedback,
                                    hinfsyn_riccati)
from pssynth.synthesis.homotopy import HomotopyOptions, homotopy_hinf
from pssynth.synthesis.norms import h2_norm, hinf_norm, least_damping, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant, InterconnectedPlant
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult)
from pssynth.synthesis.riccati import riccati_optimum
from pssynth.synthesis.static_of import static_output_feedback
from pssynth.synthesis.structure import (FixedStructure, LocalStructure, lead_lag,
                                         lead_lag2, pid, static_gain)
from pssynth.synthesis.structured import StructuredOptions, structured_h2hinf
from pssynth.synthesis.tuning import TuneOptions, tune_decentralized

__all__ = ["InterconnectedPlant", "GeneralizedPlant", "SynthesisResult", "Certificate",
           "StateSpaceController", "DecentralizedController",
           "static_output_feedback", "dynamic_output_feedback", "structured_h2hinf",
           "homotopy_hinf", "HomotopyOptions", "StructuredOptions", "tune_decentralized",
           "TuneOptions", "LMIOptions", "DynamicOptions",
           "hinf_state_feedback", "h2_state_feedback", "hinf_output_feedback",
           "hinfsyn_riccati", "hinf_optimum_riccati", "riccati_optimum",
           "LocalStructure", "FixedStructure", "lead_lag", "lead_lag2", "pid",
           "static_gain", "certify", "closed_loop", "achieved_xi", "hinf_norm",
           "h2_norm", "spectral_abscissa", "least_damping"]
