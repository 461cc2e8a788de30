"""Model updating: the registered parameters a measured closed-loop response pins down, and how far to
trust them (free parameters, the measured data, the model family, the estimate, the overlay)."""
