"""Flight-control computer: the discrete-time MRAC of dissertation §7.3, its design checks, its node."""


def kernels():
    """fcc_service.law_kernels (the continuous-time laws' compiled sample), imported when a law
    uses it: numba costs a process about 0.4 s to import, and a service flying another law (or
    none) need not pay it."""
    from fcc_service import law_kernels
    return law_kernels
