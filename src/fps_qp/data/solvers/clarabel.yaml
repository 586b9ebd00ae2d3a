# Clarabel: interior point (installed only if you add it).
kind: interior-point
settings:
  tol_gap_abs: 1.0e-12
  tol_gap_rel: 1.0e-12
  tol_feas: 1.0e-12
agreement_rtol: 1.0e-7
