"""Benchmark suites at scale: seeded tasks per robot, every method, on Dask, in a crash-safe store.

``trajopt suite CONFIG.toml --out DIR`` (:func:`run_suite`) and ``trajopt suite-report DIR``
(:func:`write_report`). See :mod:`.config` for the suite file, :mod:`.jobs` for job keys and derived jobs,
:mod:`.store` for the store and its exports, :mod:`.runner` for execution and interrupts.
"""

from .config import GeneratorConfig, MethodEntry, Settings, SuiteConfig
from .generators import GeneratedTask, generate_tasks
from .jobs import Job, expand_jobs, generated_tasks, job_key, run_job
from .runner import SuiteRun, run_suite
from .store import CSV_COLUMNS, Store, export, load_jobs

__all__ = ["CSV_COLUMNS", "GeneratedTask", "GeneratorConfig", "Job", "MethodEntry", "Settings", "Store",
           "SuiteConfig", "SuiteRun", "expand_jobs", "export", "generate_tasks", "generated_tasks", "job_key",
           "load_jobs", "run_job", "run_suite"]
