"""Device models: one family per module, pure array functions."""
