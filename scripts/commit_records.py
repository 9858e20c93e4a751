"""Commit each run record a study writes as soon as it appears, so that a lost machine loses no finished run.

Watches ``RECORDS`` (a study's ``records`` folder) every ``--every`` seconds
while any of the ``--pid`` processes (the study's shards) runs, and once more
after they end. Each new record is committed alone, with its run, best fitness,
generations, time (the run's share where seeds ran as one program) and bytes in
the message; nothing else in the index is committed with it. A commit that
fails (another git command holds the index) is tried again at the next look.

    python scripts/commit_records.py docs/results/pointmaze-authors/records --pid 1234 --pid 1235
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import time
from pathlib import Path

RECORD_FILE = "elites.npz"  # qdframe.analysis.run_record.RECORD_FILE, without importing JAX here


def running(pid: int) -> bool:
    """Whether process ``pid`` is alive."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def committed(path: Path) -> bool:
    """Whether git tracks ``path`` as it is now (no change to commit)."""
    tracked = subprocess.run(["git", "ls-files", "--error-unmatch", str(path)], capture_output=True)
    if tracked.returncode:
        return False
    return not subprocess.run(["git", "diff", "--quiet", "HEAD", "--", str(path)]).returncode


def message(records: Path, record: Path) -> str:
    """The commit message of ``record``: its run and what it gave."""
    with (record / "metrics.csv").open() as handle:
        last = list(csv.DictReader(handle))[-1]
    generations = int(float(last["generation"]))
    seconds = float(last["seconds"])
    took = f"{seconds:.0f} s" if seconds < 90 else f"{seconds / 60:.0f} minutes"
    size = sum(path.stat().st_size for path in record.iterdir() if path.is_file())
    return (
        f"Record {record.relative_to(records).as_posix()} of {records.parent.name}: best fitness "
        f"{float(last['max_fitness']):.2f}, coverage {100 * float(last['coverage']):.1f}% after "
        f"{generations} generations in {took}; {size / 1000:.0f} kB"
    )


def commit_new(records: Path) -> None:
    """Commit every record under ``records`` that git does not hold as it is, one commit each."""
    for marker in sorted(records.rglob(RECORD_FILE)):
        record = marker.parent
        if committed(marker):
            continue
        text = message(records, record)
        added = subprocess.run(["git", "add", "--", str(record)], capture_output=True)
        made = (
            added.returncode == 0
            and not subprocess.run(
                ["git", "commit", "--quiet", "-m", text, "--", str(record)], capture_output=True
            ).returncode
        )
        print(("committed: " if made else "not yet committed: ") + text, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("records", type=Path)
    parser.add_argument("--pid", type=int, action="append", default=[], help="a study process to wait for")
    parser.add_argument("--every", type=float, default=30.0, help="seconds between looks")
    arguments = parser.parse_args()
    while any(running(pid) for pid in arguments.pid):
        if arguments.records.is_dir():
            commit_new(arguments.records)
        time.sleep(arguments.every)
    if arguments.records.is_dir():
        commit_new(arguments.records)


if __name__ == "__main__":
    main()
