"""LMI/BMI synthesis on plain LTI data. Never imports pssynth.powersys or pssynth.assess.

Public API (Chapter 4 building blocks and shared containers):

- plants: :class:`InterconnectedPlant`, :class:`GeneralizedPlant`
- results: :class:`SynthesisResult`, :class:`Certificate`, :class:`StateSpaceController`,
  :class:`DecentralizedController`
- synthesis: :func:`hinf_state_feedback`, :func:`h2_state_feedback`,
  :func:`hinf_output_feedback`, :func:`hinfsyn_riccati`
- checks: :func:`certify`, :func:`closed_loop`, :func:`achieved_xi`
- norms: :func:`hinf_norm`, :func:`h2_norm`, :func:`spectral_abscissa`,
  :func:`least_damping`
"""

from pssynth.synthesis.certify import achieved_xi, certify, closed_loop
from pssynth.synthesis.hinf import (h2_state_feedback, hinf_output_feedback,
                                    hinf_state_feedback, hinfsyn_riccati)
from pssynth.synthesis.norms import h2_norm, hinf_norm, least_damping, spectral_abscissa
from pssynth.synthesis.plant import GeneralizedPlant, InterconnectedPlant
from pssynth.synthesis.results import (Certificate, DecentralizedController,
                                       StateSpaceController, SynthesisResult)

__all__ = ["InterconnectedPlant", "GeneralizedPlant", "SynthesisResult", "Certificate",
           "StateSpaceController", "DecentralizedController", "hinf_state_feedback",
           "h2_state_feedback", "hinf_output_feedback", "hinfsyn_riccati", "certify",
           "closed_loop", "achieved_xi", "hinf_norm", "h2_norm", "spectral_abscissa",
           "least_damping"]
