"""IPOPT called through CasADi so that Ctrl-C (or SIGTERM) stops the program. CasADi runs
Python's signal handlers from inside a solve and turns what they raise (KeyboardInterrupt,
the CLI's SystemExit on SIGTERM) into a failed solve (status ``NonIpopt_Exception_Thrown``,
a warning) and returns: a long OCP then went on to its next window, an MPC to its next
step, as if nothing was asked. :func:`solve` raises it again after such a solve. Imports
nothing of the package."""

from __future__ import annotations

import signal
import threading

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def solve(solver, **args) -> dict:
    """``solver(**args)`` (a CasADi ``nlpsol``); what a Python handler of SIGINT or SIGTERM
    raised during the solve (KeyboardInterrupt under Python's default) is raised after it.
    Handlers stay the caller's; outside the main thread the call is plain (no handler runs
    there)."""
    if threading.current_thread() is not threading.main_thread():
        return solver(**args)
    previous = {sig: handler for sig in _SIGNALS if callable(handler := signal.getsignal(sig))}
    raised: list[BaseException] = []

    def relay(signum, frame):  # the caller's handler; what it raises stops IPOPT, and is kept
        try:
            previous[signum](signum, frame)
        except BaseException as exc:
            raised.append(exc)
            raise

    try:
        for sig in previous:
            signal.signal(sig, relay)
        out = solver(**args)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if raised:
        raise raised[0]
    return out
