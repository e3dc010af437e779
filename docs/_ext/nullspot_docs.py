"""Sphinx extension: the API pages and the CLI reference are generated from the code at every
build, so they cannot drift, and the build stops on a public name without a docstring."""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

from sphinx.errors import ExtensionError

import public_api

INTRO = {
    "nullspot": "Probe, contact and drive; the two-segment solver (models m1–m4); fields, resonances and operating points.",
    "nullspot.experiment": "Reading Asylum files, spectrograms, DHO branch fits, D-NS and D-ESBS from measured data.",
    "nullspot.instrument": "The instrument protocol, the virtual instrument and the automated acquisition workflow.",
    "nullspot.fem3d": "The open 3-D finite-element probe model (needs the ``fem3d`` extra).",
    "nullspot.sem": "Probe geometry from SEM images (needs the ``sem`` extra).",
    "nullspot.report": "The self-contained HTML run report.",
    "nullspot.figures": "The paper's model figures.",
}


def _write(path: Path, text: str) -> None:
    """Write only when changed, so Sphinx does not rebuild unchanged pages."""
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def api_pages(out: Path) -> None:
    """One page per package or module of :mod:`public_api`, and an index."""
    missing = public_api.missing_docstrings()
    if missing:
        raise ExtensionError("public names without a docstring: " + ", ".join(missing))
    by_section: dict[str, list] = defaultdict(list)
    for p in public_api.public_names():
        by_section[p.section].append(p)
    index = ["API reference", "=============", "",
             "Every public name, generated from its docstring. Equations cite the paper's Supplementary "
             "Note 1 (S1–S18); see :doc:`/equations` for the equation → function table.", "",
             ".. toctree::", "   :maxdepth: 1", ""]
    for section, names in by_section.items():
        index.append(f"   {section}")
        lines = [section, "=" * len(section), "", INTRO.get(section, ""), "",
                 f".. currentmodule:: {section}", ""]
        lines += [".. autosummary::", ""] + [f"   {p.name.rsplit('.', 1)[1]}" for p in names if p.kind != "data"] + [""]
        for p in names:
            short = p.name.rsplit(".", 1)[1]
            if p.kind == "class":
                lines += [f".. autoclass:: {short}", "   :members:", "   :show-inheritance:", ""]
            elif p.kind == "function":
                lines += [f".. autofunction:: {short}", ""]
            else:
                value = " ".join(repr(p.obj).split())
                value = value if len(value) <= 120 else value[:117] + "..."
                lines += [f".. py:data:: {short}", f"   :value: {value}", ""]
                lines += [f"   {line}" for line in _attribute_doc(section, short)] + [""]
        _write(out / f"{section}.rst", "\n".join(lines))
    _write(out / "index.rst", "\n".join(index) + "\n")


def _attribute_doc(section: str, name: str) -> list[str]:
    """The ``#:`` comment above a module constant, looked up where the package's lazy map defines it."""
    import importlib

    from sphinx.pycode import ModuleAnalyzer

    module = importlib.import_module(section)
    candidates = [section]
    if name in getattr(module, "_LAZY", {}):
        candidates.insert(0, f"{section}.{module._LAZY[name]}")
    for candidate in candidates:
        try:
            docs = ModuleAnalyzer.for_module(candidate).find_attr_docs()
        except Exception:  # noqa: BLE001 - a module without source: no comment to show
            continue
        if ("", name) in docs:
            return [escape_plain_text(line) for line in docs[("", name)]]
    return []


def _default(param) -> str:
    d = param.default
    if d is None or (isinstance(d, (list, tuple, str)) and len(d) == 0) or (getattr(param, "is_flag", False) and d is False):
        return ""
    if isinstance(d, (list, tuple)):
        d = ",".join(map(str, d))
    return f"``{d}``"


def cli_page(out: Path) -> None:
    """Every command of the ``nullspot`` typer app with each option, its default and its help."""
    import typer

    from nullspot.cli import app

    group = typer.main.get_command(app)
    lines = ["Command-line reference", "======================", "",
             "Generated from the ``nullspot`` command line itself at every documentation build. "
             "Units are in the option names or their help; ``nullspot COMMAND --help`` prints the same.", ""]
    for name in sorted(group.commands):
        cmd = group.commands[name]
        title = f"nullspot {name}"
        lines += [title, "-" * len(title), ""]
        help_text = (cmd.help or "").strip()
        if not help_text:
            raise ExtensionError(f"the command 'nullspot {name}' has no help text")
        lines += [_cli_text(help_text), "", ".. code-block:: text", "",
                  "   " + " ".join(["nullspot", name] + cmd.collect_usage_pieces(_Ctx(cmd))), ""]
        rows = []
        for p in cmd.params:
            flags = ", ".join(f"``{o}``" for o in (list(p.opts) + list(getattr(p, "secondary_opts", []))))
            kind = "argument" if p.param_type_name == "argument" else p.type.name.upper()
            text = _cli_text(" ".join((getattr(p, "help", None) or "").split()))
            if p.param_type_name == "argument":
                flags = f"``{p.name.upper()}``"
            rows.append((flags, kind, _default(p), text))
        if rows:
            lines += [".. list-table::", "   :header-rows: 1", "   :widths: 22 9 12 57", "",
                      "   * - option", "     - type", "     - default", "     - meaning"]
            for r in rows:
                lines += [f"   * - {r[0]}"] + [f"     - {c}" for c in r[1:]]
            lines.append("")
    _write(out / "cli.rst", "\n".join(lines))


def _cli_text(text: str) -> str:
    """Help text as reST: `code` and --options as literals (no smart dashes), maths escaped."""
    text = re.sub(r"(?<![`\w])`([^`]+)`(?!`)", r"``\1``", text)
    text = re.sub(r"(?<![`\w-])(--[\w][\w-]*)", r"``\1``", text)
    return "\n".join(escape_plain_text(line) for line in text.splitlines())


class _Ctx:
    """The minimal click context ``collect_usage_pieces`` needs."""

    def __init__(self, command):
        self.command = command
        self.help_option_names = ["--help"]


#: spans of a docstring line that are reST markup on purpose: ``literals``, :roles:`targets`,
#: `interpreted`, **strong** and *emphasis* (word characters at both inner edges)
_MARKUP = re.compile(r"``.+?``|:[\w:.-]+:`[^`]+`|`[^`]+`_{0,2}|\*\*\S(?:.*?\S)?\*\*|(?<![\w*])\*\w(?:[^*]*\w)?\*(?![\w*])")


def escape_plain_text(line: str) -> str:
    """Escape ``|`` and ``*`` that the docstrings use as maths (|z(x)|, k*, ω*) outside reST markup."""
    if line.lstrip().startswith((">>>", "...")):
        return line
    out, last = [], 0
    for m in _MARKUP.finditer(line):
        out.append(line[last:m.start()].replace("|", r"\|").replace("*", r"\*"))
        out.append(m.group(0))
        last = m.end()
    out.append(line[last:].replace("|", r"\|").replace("*", r"\*"))
    return "".join(out)


def _escape_docstring(app, what, name, obj, options, lines) -> None:
    in_literal = False
    for i, line in enumerate(lines):
        stripped = line.strip()
        if in_literal and stripped and not line.startswith((" ", "\t")):
            in_literal = False
        if not in_literal:
            lines[i] = escape_plain_text(line)
        if stripped.endswith("::"):
            in_literal = True


def _documented_names() -> dict[str, str]:
    """Defining path (module.qualname) -> the path it is documented under."""
    out = {}
    for p in public_api.public_names():
        if p.kind != "data":
            out.setdefault(f"{p.obj.__module__}.{p.obj.__qualname__}", p.name)
        out.setdefault(p.name, p.name)
    return out


def _link_equation_index(app, docname, source) -> None:
    """Turn the code names of docs/equations.md into links to their API entries (the file itself
    stays plain Markdown, which tests/test_equation_index.py parses)."""
    if docname != "equations":
        return
    names = _documented_names()

    def link(m):
        name = m.group(1)
        parts = name.split(".")
        for i in range(len(parts), 1, -1):
            head = ".".join(parts[:i])
            if head in names:
                target = ".".join([names[head], *parts[i:]])
                return f"{{py:obj}}`{name} <{target}>`"
        return m.group(0)

    source[0] = re.sub(r"(?<!`)`(nullspot(?:\.\w+)+)`(?!`)", link, source[0])


def generate(app) -> None:
    src = Path(app.srcdir)
    api_pages(src / "api")
    cli_page(src)


def setup(app):
    app.connect("builder-inited", generate)
    app.connect("autodoc-process-docstring", _escape_docstring)
    app.connect("source-read", _link_equation_index)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
