"""Write the golden fixtures of ``tests/test_golden.py`` (run from the repository root, only when an output
is meant to change, and say why in the commit): ``python tests/golden/record.py [NAME ...]``. The reproduction
report's golden (``reproduction_report.json``, synthetic results) is written by its own test:
``PIEZONAV_GOLDEN_WRITE=1 python -m pytest tests/experiments/test_matrix_runner.py -k markdown_is_unchanged``."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).parent))
import _golden as g  # noqa: E402

from piezonav.xla import configure_xla_cpu  # noqa: E402

configure_xla_cpu()     # as the tests' conftest does


def _report(tmp: Path, **kw):
    data, md = g.harvest_report(tmp, **kw)
    return {"results": data, "markdown": md}


RECORDERS = {
    "harvest_report": lambda tmp: _report(tmp),
    "harvest_report_full": lambda tmp: _report(tmp, frame=True, circuit=True),
    "harvest_commands": g.harvest_commands,
    "env_rollouts": lambda tmp: g.env_rollouts(),
    "experiment_plan": lambda tmp: g.experiment_plan(),
    "tiny_training": lambda tmp: g.tiny_training(),
}

if __name__ == "__main__":
    names = sys.argv[1:] or list(RECORDERS)
    with threadpool_limits(limits=1, user_api="blas"), tempfile.TemporaryDirectory() as tmp:
        for name in names:
            g.save(name, RECORDERS[name](Path(tmp)))
            print(f"wrote tests/golden/{name}.json")
