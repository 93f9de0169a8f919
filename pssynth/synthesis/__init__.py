"""LMI/BMI synthesis on plain LTI data. Never imports pssynth.powersys or pssynth.assess."""
