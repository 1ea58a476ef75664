"""Layer 5: reading a run: the paper's claims as measured (``metrics``) and the figures (``plots``)."""
