"""CasADi formulations of the minimum-time rendezvous (installed as ``intercept.optim``).

casadi is imported only by the modules that need it, never at package import time.
"""

__all__: list[str] = []
