"""Exceptions that pardem turns into one clear line and a non-zero exit.

Exit status of the command line: 2 for an error the user can fix in the input (:class:`PardemError`,
:class:`ConfigError`), 74 (``EX_IOERR`` of sysexits.h) when the run folder cannot be written
(:class:`RunIOError`: a full disk, a read-only file system), 3 when a scenario ran but its own checks failed.
"""

#: exit status of an input error, an I/O error of the run folder and a failed scenario check
EXIT_INPUT = 2
EXIT_IO = 74
EXIT_CHECKS = 3


class PardemError(Exception):
    """An error the user can fix: the command line prints ``pardem: error: <message>`` and exits 2."""

    exit_code = EXIT_INPUT


class ConfigError(PardemError):
    """A scenario key or value is wrong. The message names the key and the reason."""

    def __init__(self, key: str, reason: str):
        super().__init__(f"{key}: {reason}")
        self.key = key
        self.reason = reason


class SimulationError(PardemError):
    """The simulation cannot go on (a particle left the domain, a timestep limit was broken, ...)."""


class RunIOError(PardemError):
    """Writing the run folder failed (no space left, read-only, ...); the message names the file and says which
    checkpoint is intact. Exit status 74."""

    exit_code = EXIT_IO


class FolderInUse(PardemError):
    """Another live process holds the run folder's lock (:mod:`pardem.lock`)."""


def os_reason(e: OSError) -> str:
    """The short reason of an OSError (``no space left on device``), also for h5py's errors that carry the
    errno only in their text."""
    import errno as _errno
    import os
    if e.errno:
        return os.strerror(e.errno).lower()
    text = str(e)
    for code in (_errno.ENOSPC, _errno.EROFS, _errno.EACCES, _errno.EDQUOT, _errno.EIO):
        name = os.strerror(code)
        if name.lower() in text.lower() or f"errno = {code}" in text:
            return name.lower()
    return text.splitlines()[0][:160] if text else type(e).__name__
