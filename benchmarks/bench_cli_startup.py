"""Benchmark: start-up of the ``pssynth`` command line, median of whole calls.

Times, as whole processes, ``pssynth cases`` and ``pssynth --help`` against two floors
run in the same rounds: ``python -c pass`` (the interpreter) and ``python -c "import
typer"`` (the command-line framework, which every call pays). The commands are run
interleaved, one of each per round, so that a change of load on the machine touches
all of them alike; the medians, the minima and the excess over each floor are printed.

Run: ``python benchmarks/bench_cli_startup.py [--rounds 11]``. The ``pssynth`` script
beside the running interpreter is used when there is one, else ``python -m
pssynth.cli``.

Measured (2 cores shared with other work, ``taskset -c 1``, load average about 1,
11 rounds): ``python -c pass`` 0.05 s, ``import typer`` 0.33 s, ``pssynth cases``
0.45 s, ``pssynth --help`` 0.53 s (both 1.3-1.7 s before the imports were made lazy).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def _pssynth_command() -> list[str]:
    script = Path(sys.executable).with_name("pssynth")
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    return [sys.executable, "-m", "pssynth.cli"]


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=11, help="calls of each command (>= 5)")
    args = ap.parse_args(argv)
    rounds = max(5, args.rounds)
    cli = _pssynth_command()
    interp, framework = "python -c pass", "python -c 'import typer'"
    commands = {
        interp: [sys.executable, "-c", "pass"],
        framework: [sys.executable, "-c", "import typer"],
        "pssynth cases": cli + ["cases"],
        "pssynth --help": cli + ["--help"],
    }
    for cmd in commands.values():          # warm the file cache and the byte-code
        _wall(cmd)
    times: dict[str, list[float]] = {k: [] for k in commands}
    for _ in range(rounds):
        for name, cmd in commands.items():
            times[name].append(_wall(cmd))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"{' '.join(cli)}; {rounds} rounds; load average {os.getloadavg()[0]:.2f}")
    print(f"{'command':28s} {'median (s)':>10s} {'min (s)':>8s} {'- python':>9s} "
          f"{'- typer':>8s}")
    for name, v in times.items():
        print(f"{name:28s} {med[name]:10.3f} {min(v):8.3f} {med[name] - med[interp]:9.3f} "
              f"{med[name] - med[framework]:8.3f}")


if __name__ == "__main__":
    main()
