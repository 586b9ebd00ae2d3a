# ProxQP (proxsuite): proximal augmented Lagrangian, dense backend for these small problems.
# eps_abs 1e-12 fails to converge on the ill-conditioned 20-link H (cond ~6e4); 1e-10 agrees
# with the closed form to ~1e-12.
kind: augmented-lagrangian
settings:
  backend: dense
  eps_abs: 1.0e-10
  eps_rel: 0.0
agreement_rtol: 1.0e-8
