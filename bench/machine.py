"""What the benchmarks print about the machine they ran on (imported by the scripts beside it)."""
from __future__ import annotations

import platform


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else what the platform says."""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_state() -> tuple[tuple[float, float], tuple[float, float, float]]:
    """(bench/speed.py's ``machine_speed_us``: us per J, one thread / all threads; the load average) now."""
    import os

    from speed import machine_speed_us  # bench/speed.py, beside this module

    return machine_speed_us(), os.getloadavg()


def state_sentence(before, after, speed_note: str = "") -> str:
    """The results' sentence on the machine's speed and load before and after the timings
    (:func:`machine_state` twice); ``speed_note``: said after the speeds, e.g. a reference run's."""
    (s0, l0), (s1, l1) = before, after
    return (f"Machine speed (`machine_speed_us`, us per J, one thread / all threads; lower is faster) before: "
            f"{s0[0]:.1f} / {s0[1]:.1f}, after: {s1[0]:.1f} / {s1[1]:.1f}{speed_note}. Load average (1/5/15 min) "
            f"before: {l0[0]:.2f} / {l0[1]:.2f} / {l0[2]:.2f}, after: {l1[0]:.2f} / {l1[1]:.2f} / {l1[2]:.2f}.")
