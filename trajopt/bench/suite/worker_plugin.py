"""The Dask worker plugin of the suite runner (its own module: the executor child does not import Dask)."""

from __future__ import annotations

from distributed import WorkerPlugin
from distributed.core import Status

from .executor import kill_child


class ExecutorTeardown(WorkerPlugin):
    """Dask worker plugin: a closing worker kills its executor child.

    Without it, a worker asked to close while a job ran waited for the job (its executor thread blocks interpreter
    exit) until the nanny killed it 4 s later (``Worker process still alive after 4.0 seconds, killing``): a Ctrl-C
    of `trajopt suite` took 7-10 s to end the run (2026-12-22, a 2-core machine; the test allows 10 s).
    Dask calls ``teardown`` before it shuts the worker's executor down.
    """

    name = "trajopt-executor-teardown"

    def teardown(self, worker) -> None:
        """Kill the executor child of the closing worker's process (a job waiting on it returns at once).

        Dask also tears a plugin down when a client registers one of the same name on a running worker: every suite
        run after the first on an external worker (``--scheduler``) did, and killed the executor child its first
        job was then given, stored as ``crashed`` ("killed by SIGKILL (memory limit?)"; campaign 5). A running or
        paused worker keeps its child.
        """
        if getattr(worker, "status", None) in (Status.running, Status.paused):
            return
        kill_child()
