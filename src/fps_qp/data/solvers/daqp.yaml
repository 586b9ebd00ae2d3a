# DAQP: dual active-set, exact on small dense problems.
# Its default primal_tol (1e-6) lets a box bound slip by up to 1e-6 rad/s, i.e. 1e-8 rad per
# step at dt = 0.01 s; 1e-12 keeps hard joint bounds to machine precision.
kind: active-set
settings:
  primal_tol: 1.0e-12
# warm: call daqp directly, keeping its workspace: the same step as qpsolvers.solve_qp
# bit for bit, ~10 us less per step.
warm: true
agreement_rtol: 1.0e-8
