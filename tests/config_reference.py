"""docs/reference/config.md made from conf/: every primary config's keys and every group's
options, each key with the comment beside it in the yaml (the yaml files are the source).
`PUSHAFF_WRITE_TABLE=1 python -m pytest tests/test_docs_links.py` rewrites the page."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"
LINE = re.compile(r"^(\s*)(- )?([^\s#:][^:#]*?):(?:\s+([^#]*?))?\s*(?:#\s?(.*))?$")
HEADER = """# Configuration reference

Every primary config of `conf/` with its keys, then every config group with its options.
Any key is a Hydra override (`key=value`; `+key=value` adds one a config lacks). The
comments beside each key in the yaml files are the longer word; this page is made from
them (`tests/config_reference.py`; `tests/test_docs_links.py` fails when it is out of
date), so the yaml files are the source when the two differ.
"""


def parse(path: Path) -> tuple[str, list[tuple[str, str, str]], bool]:
    """(description, [(dotted key, value, comment)] of the leaves, global package)."""
    lines = path.read_text().splitlines()
    desc, rows, stack, glob = [], [], [], False
    seen_key = False
    for raw in lines:
        text = raw.rstrip()
        if not text.strip():
            continue
        if text.lstrip().startswith("#"):
            body = text.lstrip()[1:].strip()
            if body.startswith("@package"):
                glob = "_global_" in body
            elif not seen_key:
                desc.append(body)
            elif rows and len(text) - len(text.lstrip()) > 0 and rows[-1][2]:
                rows[-1] = (rows[-1][0], rows[-1][1], rows[-1][2] + " " + body)
            continue
        m = LINE.match(text)
        if not m:
            continue
        seen_key = True
        indent, dash, key, value, comment = (len(m.group(1)), m.group(2), m.group(3).strip(),
                                             (m.group(4) or "").strip(), (m.group(5) or ""))
        if dash:
            indent += 2
        while stack and stack[-1][0] >= indent:
            stack.pop()
        path_key = ".".join([k for _, k in stack] + [key])
        if value:
            rows.append((path_key, value, comment.strip()))
        else:
            stack.append((indent, key))
            if comment:
                rows.append((path_key, "", comment.strip()))
    return " ".join(desc).strip(), rows, glob


def table(rows: list[tuple[str, str, str]], prefix: str, head: str = "default") -> str:
    out = [f"| key | {head} | meaning |", "|---|---|---|"]
    for k, v, c in rows:
        if not v:
            continue
        out.append(f"| `{prefix}{k}` | `{v.replace('|', '/')}` | {c.replace('|', '/')} |")
    return "\n".join(out)


def summary(rows: list[tuple[str, str, str]]) -> str:
    """The top-level keys an option sets: `k=v` for a value, `k.*` for a mapping."""
    seen, parts = set(), []
    for k, v, _ in rows:
        if k.startswith("defaults.") or k == "defaults":
            continue
        top = k.split(".")[0]
        if top in seen:
            continue
        seen.add(top)
        parts.append(f"`{top}={v}`" if "." not in k and v else f"`{top}.*`")
    return ", ".join(parts)


def render() -> str:
    parts = [HEADER, "## Primary configs\n"]
    for path in sorted(CONF.glob("*.yaml")):
        desc, rows, _ = parse(path)
        parts.append(f"### `{path.name}`\n\n{desc}\n\n{table(rows, '')}\n")
    parts.append("## Config groups\n\nA group is chosen as `<group>=<option>` "
                 "(`conf/<group>/<option>.yaml`); a group's keys then\nlive under its name "
                 "(`planner.contacts`, `rig.realism.tracking.scale`), except the groups\nof "
                 "`# @package _global_` files (`experiment`, `scale`, `system`, ...), which set "
                 "top-level keys.\n")
    for group in sorted(p for p in CONF.iterdir() if p.is_dir()):
        opts = sorted(group.glob("*.yaml"))
        if not opts:
            continue
        lines = [f"### `{group.name}`\n", "| option | what it is | keys it sets |",
                 "|---|---|---|"]
        details = []
        for path in opts:
            desc, rows, glob = parse(path)
            name = f"{group.name}={path.stem}"
            lines.append(f"| `{name}` | {desc.replace('|', '/')} | {summary(rows)} |")
            if len([r for r in rows if r[1]]) > 3:
                prefix = "" if glob else f"{group.name}."
                details.append(f"Keys of `{name}`:\n\n{table(rows, prefix, 'value')}\n")
        parts.append("\n".join(lines) + "\n")
        parts.extend(details)
    return "\n".join(parts).rstrip() + "\n"


if __name__ == "__main__":
    (ROOT / "docs/reference/config.md").write_text(render())
