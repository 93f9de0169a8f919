"""pssynth: robust decentralized power system stabilizer synthesis.

Layers (dependencies point down): ``cli`` → ``assess`` → ``powersys`` and
``synthesis`` (which never imports ``powersys``) → ``cases``.
"""

from pssynth.errors import (CaseDataError, CertificateError, ConvergenceError,
                            InfeasibleError, OptionError, PssynthError)

__version__ = "0.1.0"

__all__ = ["PssynthError", "CaseDataError", "OptionError", "ConvergenceError",
           "InfeasibleError", "CertificateError", "__version__"]
