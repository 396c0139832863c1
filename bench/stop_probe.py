"""The solver process under a phase probe, for bench/stop_latency.py (never used by the service).

    SARPLAN_BENCH_PHASE_FILE=/tmp/phase python -m bench.stop_probe <the solver process's arguments>

Runs app.services.solver_process unchanged, plus a thread that writes the planner's current phase
to the file every time it changes: the phases of bench/cancel_latency.py from the main thread's
stack, and, inside a HiGHS run, "presolve" or "solve" from HiGHS's own log (read through its
logging callback; nothing is printed).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

from bench.cancel_latency import SAMPLE_S, _phase, _stack

_highs_phase = ["presolve"]


def _watch_highs_log() -> None:
    from app.planner.exact import solver

    configure = solver._configure

    def configured(highs: Any, options: Any, time_limit_s: float) -> None:
        configure(highs, options, time_limit_s)
        highs.setOptionValue("output_flag", True)
        highs.setOptionValue("log_to_console", False)
        _highs_phase[0] = "presolve"

        def on_log(event: Any) -> None:
            text = str(getattr(event, "message", ""))
            if "Presolve reductions" in text or "Solving MIP model" in text or "Presolve: Optimal" in text:
                _highs_phase[0] = "solve"

        highs.cbLogging.subscribe(on_log)

    solver._configure = configured


def _sample(path: Path, thread_id: int) -> None:
    last = None
    while True:
        phase = _phase(_stack(thread_id))
        if phase == "solve":
            phase = _highs_phase[0]
        if phase != last:
            tmp = path.with_suffix(".tmp")
            tmp.write_text(f"{phase or 'idle'} {time.monotonic():.4f}\n")
            tmp.replace(path)
            last = phase
        time.sleep(SAMPLE_S / 2)


def main() -> None:
    from app.services import solver_process

    _watch_highs_log()
    path = Path(os.environ["SARPLAN_BENCH_PHASE_FILE"])
    threading.Thread(target=_sample, args=(path, threading.get_ident()), daemon=True).start()
    solver_process.main(sys.argv[1:])


if __name__ == "__main__":
    main()
