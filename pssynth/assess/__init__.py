"""Assessment: scenarios, sweeps, indices, baselines, report."""
