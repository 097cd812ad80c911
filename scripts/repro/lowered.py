"""A child process that yields the CPU to a build: the kernel's autogroup scheduling shares
the CPU between sessions first, so `nice` inside one session would not yield to work started
from another. The child gets a session of its own whose autogroup takes the niceness, and dies
with its parent (SIGKILL), as when it shared its parent's group.

    python3 -m repro.lowered NICE CMD [ARG ...]
runs CMD so, forwards INT, TERM and HUP to it, and exits with its status (128 + N for a
signal N), for the shell scripts that run apb outside the grid."""
import ctypes
import os
import signal
import subprocess
import sys

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
FORWARDED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)  # a terminal sends them no more
_libc = ctypes.CDLL(None, use_errno=True)  # loaded before any fork: the child only calls it


def _lower(nice, parent):
    """The child's setup, run between fork and exec in its new session."""
    _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the prctl
        os._exit(1)
    try:
        with open("/proc/self/autogroup", "w") as f:
            f.write(str(nice))
    except OSError:
        pass  # a kernel without autogroups: nice alone orders the CPU
    os.nice(nice)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, FORWARDED)  # main's mask is inherited


def start(cmd, nice, **popen_args):
    """subprocess.Popen(cmd, **popen_args) in a session of its own at `nice`."""
    parent = os.getpid()
    return subprocess.Popen(cmd, start_new_session=True,
                            preexec_fn=lambda: _lower(nice, parent), **popen_args)


def run(cmd, nice, on_signal, **popen_args):
    """Runs `cmd` as `start` does, with on_signal(child, signum) handling INT, TERM and HUP
    until it ends (it may raise); returns its exit status (-N for a signal N)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, FORWARDED)  # a signal before the handlers waits
    old = {}
    try:
        child = start(cmd, nice, **popen_args)
        for s in FORWARDED:
            old[s] = signal.signal(s, lambda signum, frame: on_signal(child, signum))
        signal.pthread_sigmask(signal.SIG_UNBLOCK, FORWARDED)
        return child.wait()
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, FORWARDED)  # also when `cmd` did not start
        for s, handler in old.items():
            signal.signal(s, handler)


def forward(child, signum):
    if child.poll() is None:
        child.send_signal(signum)


def main(argv):
    if len(argv) < 3 or not argv[1].lstrip("-").isdigit():
        sys.exit("usage: python3 -m repro.lowered NICE CMD [ARG ...]")
    try:
        rc = run(argv[2:], int(argv[1]), forward)
    except OSError as e:
        sys.exit(f"repro.lowered: {argv[2]}: {e.strerror}")
    return rc if rc >= 0 else 128 - rc


if __name__ == "__main__":
    sys.exit(main(sys.argv))
