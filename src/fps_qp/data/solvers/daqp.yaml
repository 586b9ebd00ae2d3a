# DAQP: dual active-set, exact on small dense problems.
kind: active-set
settings: {}
agreement_rtol: 1.0e-8
