"""Compile one kernel in a helper process while this process compiles another (cold cache only).

A cold first ``reset`` compiles two independent chains of Numba functions one after the
other: the ETD2 tile loop (:mod:`drill_env.kernels`) and the post-processing of the env step
(:mod:`drill_env.envs.post`).  Numba compiles under one lock per process, so threads cannot
overlap them; two processes can, since both write the same on-disk cache.  :func:`start`
launches ``python -m drill_env._compile_ahead`` to compile a dispatcher for the argument
types of a call this process will make later, and returns a :class:`Pending`; this process
goes on compiling the other chain, then :meth:`Pending.wait` s before that call, which then
loads the helper's machine code from the cache (the same code as a compile here: Numba
caches the object code it compiled).

It starts nothing unless all of these hold: the dispatcher has no compiled or cached code
for those types (a warm cache never starts a process), drill_env's functions are cached
(not the no-cache fallback of :mod:`drill_env._numba_cache`), Numba's JIT is on, the
process may use at least two CPUs, and ``DRILL_ENV_COMPILE_AHEAD`` is not ``0``.  If the
helper fails or runs past its time, this process compiles the function itself, as it would
have without it (only the time differs, never the result), and says so on the
``drill_env`` logger.
"""

from __future__ import annotations

import importlib
import logging
import os
import pickle
import subprocess
import sys
import time

ENV_VAR = "DRILL_ENV_COMPILE_AHEAD"
"""Set to ``0`` to compile everything in the calling process (no helper process)."""

WAIT_LIMIT_S = 600.0
"""Longest :meth:`Pending.wait` waits for a helper before compiling in this process (s)."""

logger = logging.getLogger("drill_env")

_started: dict = {}  # (dispatcher, signature) -> its Pending, so that a second caller waits on the same helper


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity where the OS reports one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def enabled(environ=None) -> bool:
    """Whether compiling ahead is allowed: ``DRILL_ENV_COMPILE_AHEAD`` is not ``0``, Numba's
    JIT is on and this process may use two CPUs or more."""
    environ = os.environ if environ is None else environ
    if environ.get(ENV_VAR, "1").strip() == "0":
        return False
    from numba.core import config

    return not config.DISABLE_JIT and usable_cpus() >= 2


def signature_of(args) -> tuple:
    """The Numba argument types a call with ``args`` from Python dispatches on."""
    from numba import typeof

    return tuple(typeof(a) for a in args)


def is_available(dispatcher, sig) -> bool | None:
    """Whether ``dispatcher`` has code for the argument types ``sig``: compiled in this
    process, or in its on-disk cache (True); neither (False); None when it is not a cached
    Numba dispatcher (no cache to share with a helper)."""
    from numba.core.caching import FunctionCache
    from numba.core.dispatcher import Dispatcher

    if not isinstance(dispatcher, Dispatcher) or not isinstance(getattr(dispatcher, "_cache", None), FunctionCache):
        return None
    if tuple(sig) in dispatcher.overloads:
        return True
    cache = dispatcher._cache
    key = cache._index_key(tuple(sig), dispatcher.targetctx.codegen())
    return key in cache._cache_file._load_index()


class Pending:
    """A helper process compiling ``dispatcher`` for ``sig`` into the shared cache."""

    def __init__(self, dispatcher, sig, process: subprocess.Popen):
        self.dispatcher = dispatcher
        self.sig = sig
        self.process = process
        self.started = time.monotonic()
        self.returncode: int | None = None

    def wait(self, timeout_s: float = WAIT_LIMIT_S) -> bool:
        """Wait for the helper (at most ``timeout_s``; then it is killed).  True when it
        compiled and cached the function; otherwise this process compiles it at its call."""
        if self.returncode is None:
            try:
                self.returncode = self.process.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.returncode = self.process.wait()
                logger.info("drill_env: the helper compiling %s ran past %.0f s; compiling it here",
                            self.dispatcher.__name__, timeout_s)
                return False
        if self.returncode != 0:
            logger.info("drill_env: the helper compiling %s exited with status %s; compiling it here",
                        self.dispatcher.__name__, self.returncode)
        return self.returncode == 0


def helper_environment(environ=None) -> dict:
    """The helper's environment: ``environ`` (default this process's, whose
    ``NUMBA_CACHE_DIR`` :mod:`drill_env._numba_cache` may have set), with this process's
    ``sys.path`` ahead of its ``PYTHONPATH``, so that the helper imports the same drill_env
    (and writes the cache this process reads)."""
    env = dict(os.environ if environ is None else environ)
    paths = [p for p in sys.path if p] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys(paths))
    return env


def start(dispatcher, args, environ=None) -> Pending | None:
    """Start compiling ``dispatcher`` for the types of ``args`` in a helper process, when
    that can save time (see the module docstring); None when nothing was started."""
    try:
        if not enabled(environ):
            return None
        sig = signature_of(args)
        if is_available(dispatcher, sig) is not False:
            return None
        if (dispatcher, sig) in _started:  # a helper of this process is still at it
            return _started[(dispatcher, sig)]
        module = dispatcher.py_func.__module__
        name = next(k for k, v in vars(sys.modules[module]).items() if v is dispatcher)  # closures too
        payload = pickle.dumps((module, name, sig))
        process = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                   env=helper_environment(environ))
        process.stdin.write(payload)
        process.stdin.close()
    except Exception as exc:  # an optimisation only: the call compiles here as before
        logger.info("drill_env: no helper process for %s (%s: %s)", getattr(dispatcher, "__name__", dispatcher),
                    type(exc).__name__, exc)
        return None
    logger.debug("drill_env: compiling %s in a helper process (pid %s)", dispatcher.__name__, process.pid)
    pending = _started[(dispatcher, sig)] = Pending(dispatcher, sig, process)
    return pending


def main(stream=None) -> int:
    """The helper: read (module, attribute name, signature) from ``stream`` (stdin) and
    compile that module attribute's dispatcher for the signature, into the cache."""
    stream = sys.stdin.buffer if stream is None else stream
    module, name, sig = pickle.load(stream)  # written by start() in the parent process
    getattr(importlib.import_module(module), name).compile(sig)
    return 0


if __name__ == "__main__":
    sys.exit(main())
