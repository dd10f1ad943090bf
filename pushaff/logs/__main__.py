"""`python -m pushaff.logs`: describe a log, check a directory of them, or `render` a video."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from pushaff.core.errors import InputFileError, MissingFileError
from pushaff.logs.reader import CorruptLogError, check_head, logs_in, read_records  # noqa: F401


# ---- CLI --------------------------------------------------------------------------------
def describe(path: str | Path) -> str:
    """Topics, message counts, duration, metadata and summary of a log, as text."""
    records, complete = read_records(path)
    counts: dict[tuple[str, str], int] = {}
    for r in records:
        counts[(r.topic, r.schema)] = counts.get((r.topic, r.schema), 0) + 1
    times = [r.log_time for r in records]
    duration = (max(times) - min(times)) * 1e-9 if times else 0.0
    lines = [f"file:      {path}{'' if complete else '  (UNFINISHED: writer did not close)'}",
             f"messages:  {len(records)}", f"duration:  {duration:.3f} s", "topics:"]
    width = max([len(t) for t, _ in counts] + [5])
    lines += [f"  {t:<{width}}  {n:>6}  {s}" for (t, s), n in counts.items()]
    for r in records:
        if r.topic == "/pushaff/metadata":
            lines.append(f"object:    {r.data['object']['name']}   goal: {r.data['goal']}")
            lines.append("metadata:  " + json.dumps(r.data["metadata"], indent=2))
        elif r.topic == "/pushaff/summary":
            lines.append("summary:   " + json.dumps(r.data["summary"], indent=2))
    return "\n".join(lines)


def status_line(path: str | Path) -> tuple[str, bool]:
    """One line about a log (OK / UNFINISHED / CORRUPT / UNREADABLE, messages, duration,
    object, summary) and whether it is usable (not corrupt nor unreadable)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an unfinished file: said in the line
            records, complete = read_records(path)
    except CorruptLogError as e:
        return f"{path}: CORRUPT  {str(e).split(': ', 1)[-1]}", False
    except InputFileError as e:
        return f"{path}: UNREADABLE  {str(e).split(': ', 1)[-1]}", False
    try:
        check_head(path, next((r.data for r in records if r.topic == "/pushaff/metadata"),
                              None))
    except InputFileError as e:
        return f"{path}: UNREADABLE  {str(e).split(': ', 1)[-1]}", False
    times = [r.log_time for r in records]
    duration = (max(times) - min(times)) * 1e-9 if times else 0.0
    parts = [f"{path}: {'OK' if complete else 'UNFINISHED'}", f"{len(records)} messages",
             f"{duration:.1f} s"]
    for r in records:
        if r.topic == "/pushaff/metadata":
            parts.append(f"object {r.data['object']['name']}")
        elif r.topic == "/pushaff/summary":
            parts.append("summary " + json.dumps(r.data["summary"], separators=(",", ":")))
    return ", ".join(parts), True


def main(argv: list[str] | None = None) -> int:
    """A file: its description (a corrupt or unreadable one is an error). A directory: one
    line per .mcap log under it (recursively); status 1 if any is corrupt or unreadable.
    `render ...`: an episode video (pushaff.logs.render)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["render"]:
        from pushaff.logs.render import main as render

        return render(argv[1:])
    ap = argparse.ArgumentParser(prog="python -m pushaff.logs", description=describe.__doc__)
    ap.add_argument("paths", type=Path, nargs="+", metavar="file|dir",
                    help="episode log (.mcap), or a directory of them (one line each); "
                    "`render <logs> --out <mp4|gif|png>` renders a video")
    args = ap.parse_args(argv)
    bad = 0
    for path in args.paths:
        if path.is_dir():
            logs = logs_in(path)
            if not logs:
                raise InputFileError(f"{path}: no .mcap episode logs in this directory")
            for log in logs:
                line, ok = status_line(log)
                print(line)
                bad += not ok
            if bad:
                print(f"{bad} of {len(logs)} logs under {path} are corrupt or unreadable",
                      file=sys.stderr)
        elif len(args.paths) > 1:
            line, ok = status_line(path)
            print(line)
            bad += not ok
        else:
            if not path.exists():
                raise MissingFileError(f"no such episode log: {path} (give an .mcap file or a "
                                       f"directory of them)")
            print(describe(path))
            line, ok = status_line(path)  # a version this pushaff does not read: status 1
            if not ok:
                print(line, file=sys.stderr)
                bad += 1
    return 1 if bad else 0


if __name__ == "__main__":
    from pushaff.core.entry import cli

    sys.exit(cli(main))
