"""The paper's control laws in polar coordinates (Eqs. 14, 20, 26) and their adaptation.

Modules
-------
law
    One evaluation each of the kinematic, robust and adaptive robust laws.
law_engine
    `evaluate`, the plain-float engine all three share.
law_result
    `LawResult`: the voltage and its diagnostics.
adaptation, adaptation_options
    The estimate update (``alpha_hat``, ``beta_hat``, ``f_hat``) and its options.
robustness
    Theorem 1's condition ``k2 >= k_max / alpha`` for a configuration.
"""
