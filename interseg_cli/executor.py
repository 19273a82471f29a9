"""Where the batch jobs' tasks run: this process, a local process pool, or a Ray cluster.

One abstraction for every batch job (extract-features: one task per recording; evaluate: one
task per episode; the demonstration job: one task per scene). A task is ``fn(arg)`` with a
picklable ``fn`` (a module-level function) and ``arg``; it must be a pure function of ``arg``
(any seed it needs is part of ``arg``, never drawn per worker), so the results do not depend on
the executor, the number of workers or the order tasks finish in. :func:`run_tasks` returns the
results by task index; callers assemble their outputs in task order, so the same inputs give the
same output files byte for byte under either executor.

A task that raises is retried once (``Executor.retries``) after every other task had its first
try; if it fails again it is reported by name in :attr:`TaskReport.failures` and the others go
on. ``on_done`` runs in the calling process as each task completes (progress, saving a result so
an interrupted job resumes), so outputs are written where the job was started, never on a
worker.

With ``kind="ray"`` tasks go to ``ray.init(address=...)``: ``address`` None starts a local
runtime for this run (and stops it afterwards); ``"auto"`` or ``"ray://host:10001"`` joins a
running cluster. Ray is an optional dependency (``pip install interseg[ray]``). Inputs are read
where the task runs: a recording path in a task must be readable on every worker node (a shared
file system, or the same path on each node), and the package must be installed on the workers.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from interseg_cli.errors import ConfigError

KINDS: tuple[str, ...] = ("process", "ray")


@dataclass(frozen=True)
class Executor:
    """How to run tasks: ``kind`` (process | ray), ``workers`` (process: pool size, 1 = in
    this process; ray with a local runtime: CPUs it may use), ``address`` (ray only: None = a
    local runtime), ``retries`` (extra attempts of a failed task)."""

    kind: str = "process"
    workers: int = 1
    address: str | None = None
    retries: int = 1

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ConfigError(f"--executor {self.kind!r}: choose from {', '.join(KINDS)}")
        if self.workers < 1:
            raise ConfigError(f"--jobs {self.workers}: must be >= 1")
        if self.address is not None and self.kind != "ray":
            raise ConfigError("--ray-address needs --executor ray")
        if self.retries < 0:
            raise ConfigError(f"executor retries must be >= 0, got {self.retries}")


@dataclass
class TaskFailure:
    """A task that failed on every attempt: its name and the last error (one line)."""

    name: str
    error: str
    attempts: int


@dataclass
class TaskReport:
    """Results by task index (failed tasks absent) and the failures in task order."""

    results: dict[int, Any] = field(default_factory=dict)
    failures: list[TaskFailure] = field(default_factory=list)

    def failure_summary(self, what: str = "task") -> str:
        """One line naming the failed tasks (empty when none failed)."""
        if not self.failures:
            return ""
        first = self.failures[0]
        more = (
            f" (and {len(self.failures) - 1} more: "
            + ", ".join(f.name for f in self.failures[1:6])
            + (", ..." if len(self.failures) > 6 else "")
            + ")"
        )
        return (
            f"{len(self.failures)} {what}(s) failed after {first.attempts} attempt(s): "
            f"{first.name}: {first.error}" + (more if len(self.failures) > 1 else "")
        )


def ray_available() -> bool:
    """Whether the optional Ray extra is installed."""
    import importlib.util

    return importlib.util.find_spec("ray") is not None


def _one_line(err: BaseException) -> str:
    """The first line of an error; prefixed with its type unless it is one of ours (those
    already say what and where)."""
    from interseg_cli.errors import InterSegError

    lines = str(err).strip().splitlines()
    text = lines[0] if lines else ""
    return text if isinstance(err, InterSegError) and text else f"{type(err).__name__}: {text}".rstrip(": ")


def run_tasks(
    fn: Callable[[Any], Any],
    args: Sequence[Any],
    *,
    names: Sequence[str],
    executor: Executor,
    on_done: Callable[[int, Any], None] | None = None,
) -> TaskReport:
    """Run ``fn(args[i])`` for every i; ``names[i]`` names task i in failure reports.

    ``on_done(i, result)`` is called in this process as each task succeeds. Returns the results
    by index and the tasks that failed on every attempt (see the module docstring).
    """
    if len(names) != len(args):
        raise ConfigError(f"{len(args)} tasks but {len(names)} names")
    report = TaskReport()
    todo = list(range(len(args)))
    errors: dict[int, str] = {}
    attempts = 0
    backend = _RayBackend(executor) if executor.kind == "ray" and todo else None

    def ok(i: int, result: Any) -> None:
        report.results[i] = result
        if on_done is not None:
            on_done(i, result)

    try:
        while todo and attempts <= executor.retries:
            attempts += 1
            failed: list[int] = []

            def bad(i: int, err: str, failed: list[int] = failed) -> None:
                errors[i] = err
                failed.append(i)

            if backend is not None:
                backend.run(fn, args, todo, ok, bad)
            elif executor.workers <= 1 or len(todo) <= 1:
                _run_here(fn, args, todo, ok, bad)
            else:
                _run_pool(fn, args, todo, executor.workers, ok, bad)
            todo = sorted(failed)
    finally:
        if backend is not None:
            backend.close()
    report.failures = [TaskFailure(names[i], errors[i], attempts) for i in todo]
    return report


def _run_here(
    fn: Callable[[Any], Any],
    args: Sequence[Any],
    todo: list[int],
    ok: Callable[[int, Any], None],
    bad: Callable[[int, str], None],
) -> None:
    for i in todo:
        try:
            result = fn(args[i])
        except Exception as err:  # noqa: BLE001 - a failed task is reported, the others go on
            bad(i, _one_line(err))
            continue
        ok(i, result)


def _run_pool(
    fn: Callable[[Any], Any],
    args: Sequence[Any],
    todo: list[int],
    workers: int,
    ok: Callable[[int, Any], None],
    bad: Callable[[int, str], None],
) -> None:
    """A fresh spawned pool per attempt, so a worker that died (BrokenProcessPool) only costs
    the tasks it took down, which the next attempt reruns. Workers die with this process
    (:func:`interseg_cli.procs.die_with_parent`)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from interseg_cli.procs import die_with_parent

    with ProcessPoolExecutor(
        max_workers=min(workers, len(todo)),
        mp_context=mp.get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(),),
    ) as pool:
        futs = {pool.submit(fn, args[i]): i for i in todo}
        for fut in as_completed(futs):
            i = futs[fut]
            try:
                result = fut.result()
            except Exception as err:  # noqa: BLE001 - includes BrokenProcessPool
                bad(i, _one_line(err))
                continue
            ok(i, result)


class _RayBackend:
    """Tasks as Ray remote functions; a local runtime is started (and stopped) when no address
    is given."""

    def __init__(self, executor: Executor) -> None:
        if not ray_available():
            raise ConfigError("--executor ray: Ray is not installed (pip install 'interseg[ray]')")
        import ray

        self.ray = ray
        self.started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {
                "include_dashboard": False,
                "log_to_driver": False,
                "logging_level": "ERROR",
            }
            if executor.address is None:
                # a local runtime: as many CPUs as workers asked for, a small object store (task
                # arguments and results are small: paths, settings, result rows)
                kwargs.update(num_cpus=executor.workers, object_store_memory=128 * 2**20)
                # workers import this package the way this process does
                path = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
                if path:
                    kwargs["runtime_env"] = {"env_vars": {"PYTHONPATH": os.pathsep.join(path)}}
            try:
                ray.init(address=executor.address, **kwargs)
            except Exception as err:  # noqa: BLE001 - connection/startup failures vary
                where = executor.address or "a local runtime"
                raise ConfigError(f"--executor ray: cannot start or reach {where}: {_one_line(err)}") from err
            self.started = True

    def run(
        self,
        fn: Callable[[Any], Any],
        args: Sequence[Any],
        todo: list[int],
        ok: Callable[[int, Any], None],
        bad: Callable[[int, str], None],
    ) -> None:
        ray = self.ray
        # retries are ours (by name, after the other tasks); Ray must not retry on its own
        remote = ray.remote(num_cpus=1, max_retries=0, retry_exceptions=False)(fn)
        refs = {remote.remote(args[i]): i for i in todo}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                i = refs[ref]
                try:
                    result = ray.get(ref)
                except Exception as err:  # noqa: BLE001 - RayTaskError wraps the task's error
                    cause = getattr(err, "cause", None)
                    bad(i, _one_line(cause) if isinstance(cause, BaseException) else _one_line(err))
                    continue
                ok(i, result)

    def close(self) -> None:
        if self.started:
            self.ray.shutdown()


def describe(executor: Executor) -> str:
    """``process pool (2 workers)`` / ``ray (local runtime, 2 CPUs)`` / ``ray (auto)``."""
    if executor.kind == "ray":
        return (
            f"ray ({executor.address})"
            if executor.address
            else f"ray (local runtime, {executor.workers} CPUs)"
        )
    return "this process" if executor.workers <= 1 else f"process pool ({executor.workers} workers)"
