# OSQP: first-order (ADMM). Tight tolerances so that its step matches the closed form;
# `agreement_rtol` is what the tests hold it to on an unconstrained problem.
kind: first-order
settings:
  eps_abs: 1.0e-9
  eps_rel: 1.0e-9
  polish: true
  max_iter: 20000
  verbose: false
agreement_rtol: 1.0e-5
