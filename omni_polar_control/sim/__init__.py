"""The offline simulator: scenarios, the closed loop, metrics, figures, the ``sim`` CLI."""
