"""IPOPT called through CasADi so that Ctrl-C stops the program. CasADi turns a SIGINT
during a solve into a failed solve (status ``NonIpopt_Exception_Thrown``, a warning) and
returns; a long OCP then goes on to its next window, an MPC to its next step, as if
nothing was asked. :func:`solve` raises KeyboardInterrupt after such a solve. Imports
nothing of the package."""

from __future__ import annotations

import signal
import threading


def solve(solver, **args) -> dict:
    """``solver(**args)`` (a CasADi ``nlpsol``), raising KeyboardInterrupt when SIGINT
    arrived during the solve. Wrapped only in the main thread under Python's default SIGINT
    handler; a caller with its own SIGINT policy (ignored, custom) keeps it."""
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        return solver(**args)
    arrived: list[int] = []

    def record(signum, frame):  # raised into CasADi's check, which stops IPOPT
        arrived.append(signum)
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, record)
    try:
        out = solver(**args)
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if arrived:
        raise KeyboardInterrupt
    return out
