"""IPOPT stopped at its next iteration once SIGINT / SIGTERM came (:mod:`trajopt.core.interrupts`).

CasADi checks Python's pending signals before each NLP function evaluation, and raises a KeyboardInterrupt there.
Where that evaluation is one of IPOPT's line-search trials, IPOPT takes the exception for an evaluation error,
cuts its step back and goes on: the signal was consumed and the solve (and a CasADi refinement after it) ran to
its end, 20 s and more (`tests/test_signals.py`, in CI, 2026-12-22, one of four runs). The iteration callback of
:func:`stop_options` asks IPOPT to stop (``User_Requested_Stop``) at the first iteration after the signal, wherever
CasADi's own check landed; :func:`raise_if_interrupted` then turns the stopped solve into the KeyboardInterrupt the
command line reports.
"""

from __future__ import annotations

from typing import Any

from . import interrupts


def _callback_class():
    import casadi as ca

    class _StopCallback(ca.Callback):
        """(the nlpsol's outputs) -> 1 once a signal was received (IPOPT then stops), else 0."""

        def __init__(self, name: str, nx: int, ng: int, n_p: int):
            ca.Callback.__init__(self)
            self._sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": n_p, "f": 1}
            self.construct(name, {})

        def get_n_in(self):
            return ca.nlpsol_n_out()

        def get_n_out(self):
            return 1

        def get_name_in(self, i):
            return ca.nlpsol_out(i)

        def get_name_out(self, i):
            return "stop"

        def get_sparsity_in(self, i):
            return ca.Sparsity.dense(self._sizes.get(ca.nlpsol_out(i), 0), 1)

        def eval(self, arg):
            return [1 if interrupts.requested() else 0]

    return _StopCallback


def stop_options(name: str, nx: int, ng: int, n_p: int = 0) -> dict[str, Any]:
    """The IPOPT ``nlpsol`` options of the stopping iteration callback (nx variables, ng constraints, n_p parameters).

    The callback object is in the dict, and CasADi holds no reference to it: keep the dict as long as the solver
    (otherwise IPOPT stops at its first iteration on "Callback object has been deleted").
    """
    callback = _callback_class()(f"{name}_stop", int(nx), int(ng), int(n_p))
    return {"iteration_callback": callback, "iteration_callback_ignore_errors": False}


def raise_if_interrupted(what: str) -> None:
    """KeyboardInterrupt if SIGINT / SIGTERM came (after a solve the callback stopped, or whose evaluation it hit)."""
    if interrupts.requested():
        raise KeyboardInterrupt(f"{what}: interrupted")
