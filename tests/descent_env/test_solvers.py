"""Ctrl-C during an IPOPT solve stops the program (CasADi alone turns it into a failed solve
and returns)."""

from __future__ import annotations

import os
import signal
import threading
import time

import casadi as ca
import pytest

from descent_env.solvers import solve


class _Slow(ca.Callback):
    """f(x) = exp(−x), each evaluation taking 20 ms: with no minimiser and no acceptable
    level, IPOPT steps on until its 10 s wall limit (300 iterations took 44 s), so the
    interrupt at 0.5 s always comes during the solve ((x − 3)² converged in 0.9 s, and a
    fast machine could finish before the timer)."""

    def __init__(self) -> None:
        ca.Callback.__init__(self)
        self.construct("slow", {"enable_fd": True})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def eval(self, arg):
        time.sleep(0.02)
        return [ca.exp(-arg[0])]


def _slow_solver():
    x = ca.MX.sym("x")
    slow = _Slow()
    opts = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-300, "acceptable_iter": 0,
            "max_iter": 10_000, "max_wall_time": 10.0,
            "hessian_approximation": "limited-memory"}}  # fmt: skip
    return ca.nlpsol("slow", "ipopt", {"x": x, "f": slow(x)}, opts), slow


@pytest.fixture
def python_sigint():
    """Python's own SIGINT handler for the test: a process started in the background of a
    non-interactive shell inherits SIGINT ignored (POSIX), and Python then installs none
    (the interrupt never reaches the solve: this module's tests failed so, run that way)."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


def test_sigint_during_a_solve_raises_keyboard_interrupt_and_restores_the_handler(python_sigint):
    solver, _keep = _slow_solver()
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        solve(solver, x0=0.0)
    assert time.perf_counter() - t0 < 5.0  # stopped, not solved to max_iter
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


class _Stop(Exception):
    pass


def test_sigterm_under_a_raising_handler_is_raised_after_the_solve():
    """A caller's SIGTERM handler that raises (the CLI's raises SystemExit; here another
    exception, as SystemExit raised inside this test's Python callback would end pytest):
    CasADi swallowed that too."""

    def terminate(signum, frame):
        raise _Stop(signum)

    before = signal.signal(signal.SIGTERM, terminate)
    try:
        solver, _keep = _slow_solver()
        threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM)).start()
        with pytest.raises(_Stop):
            solve(solver, x0=0.0)
        assert signal.getsignal(signal.SIGTERM) is terminate  # the caller's, back
    finally:
        signal.signal(signal.SIGTERM, before)


def test_casadi_alone_swallows_the_interrupt(python_sigint):
    """Why :func:`solve` exists: the bare call returns a failed solve instead of raising."""
    solver, _keep = _slow_solver()
    timer = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        solver(x0=0.0)
    except KeyboardInterrupt:  # a CasADi that raises it: this module would not be needed
        pytest.fail("CasADi raised the interrupt itself")
    assert not solver.stats()["success"]
    assert solver.stats()["return_status"] == "NonIpopt_Exception_Thrown"


def test_a_solve_without_interrupt_returns_the_solution():
    x = ca.MX.sym("x")
    solver = ca.nlpsol("q", "ipopt", {"x": x, "f": (x - 3) ** 2}, {"print_time": False,
                       "ipopt": {"print_level": 0, "sb": "yes"}})  # fmt: skip
    assert float(solve(solver, x0=0.0)["x"]) == pytest.approx(3.0)
