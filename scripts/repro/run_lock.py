"""The work dir's lock: one `scripts/reproduce run` at a time. The run holds an exclusive flock
on WORK/lock (its apb children inherit it, so a unit's apb keeps it until it ends) and writes
into it the unit it is running, which `status` reads while the lock is held."""
import fcntl
import os
import time

from .machine import ReproError


def take(work):
    """Locks `work` for this run (an fd kept open until the process ends) or refuses."""
    fd = os.open(os.path.join(work, "lock"), os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise ReproError(f"another scripts/reproduce run (or an apb it started) holds "
                         f"{work}/lock; wait for it to end")
    return fd


def mark(fd, unit_id):
    """Records in the held lock that `unit_id` runs from now on."""
    text = f"{unit_id} {time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}\n".encode()
    os.ftruncate(fd, 0)
    os.pwrite(fd, text, 0)


def running(work):
    """(unit id, start time) of the unit a run holding `work`'s lock is running; None when no
    run holds it, ("", "") when one does but has not started a unit yet."""
    try:
        fd = os.open(os.path.join(work, "lock"), os.O_RDONLY)
    except FileNotFoundError:
        return None
    try:
        try:  # a shared lock is refused only while a run holds the exclusive one
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            words = os.read(fd, 4096).decode(errors="replace").split()
            return (words[0], words[1]) if len(words) == 2 else ("", "")
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)
