"""Exact methods: the state search, the RP MILP (eqs. 1-9) and its flow relaxation, their size
counts, and the HiGHS boundary (``solver``), past which no Pyomo or HiGHS object travels."""
