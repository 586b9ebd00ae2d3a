# OSQP: first-order (ADMM). Tight tolerances so that its step matches the closed form;
# `agreement_rtol` is what the tests hold it to on an unconstrained problem.
kind: first-order
settings:
  eps_abs: 1.0e-9
  eps_rel: 1.0e-9
  polishing: false    # osqp >= 1.0 name; polishing prints to stdout even with verbose off
  raise_error: false  # report failure as no solution (fps-qp raises its own NoSolutionFound)
  max_iter: 20000
  verbose: false
agreement_rtol: 1.0e-5
