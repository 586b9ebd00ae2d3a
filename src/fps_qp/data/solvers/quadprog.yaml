# quadprog (Goldfarb-Idnani active set). GPL: installed only with the `gpl` extra.
kind: active-set
settings: {}
agreement_rtol: 1.0e-8
