"""Griffe extension for the docs build: the reStructuredText bits of the docstrings as Markdown.

The docstrings use numpydoc with Sphinx cross-reference roles (``:class:`BenchParams```,
``:func:`~ehservo.control.design_params```) and a few RST simple tables, which Markdown would
print literally or run together. This turns each role into inline code (the last dotted part
when the target starts with ``~``) and each simple table (three ``====`` rule lines) into a
code block. Loaded by mkdocstrings (``extensions`` in mkdocs.yml); the sources are not changed.

:class:`FieldMetadata` documents each settings field from its one declaration
(:func:`ehservo.fields.quantity`): the field's description, unit and range become the
attribute's docstring, and its default the attribute's value.
"""

from __future__ import annotations

import dataclasses
import importlib
import re
import sys
from pathlib import Path

import griffe

_SRC = str(Path(__file__).resolve().parent.parent / "src")

_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|obj|exc|const):`(~?)([^`]+)`")


_RULE = re.compile(r"^\s*=+(\s+=+)+\s*$")


def _tables_as_code(text: str) -> str:
    out, table, rules = [], [], 0
    for line in text.splitlines():
        if _RULE.match(line) or table:
            table.append(line)
            rules += bool(_RULE.match(line))
            if rules == 3:
                out += ["```", *table, "```"]
                table, rules = [], 0
        else:
            out.append(line)
    return "\n".join(out + table)


def _code(match: re.Match) -> str:
    tilde, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


class RstToMarkdown(griffe.Extension):
    """Sphinx roles as inline code, RST simple tables as code blocks, in every docstring."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = _tables_as_code(_ROLE.sub(_code, obj.docstring.value))


def field_docs(cls) -> dict:
    """Field name -> (docstring, default's repr, or None for a required field) of the
    dataclass ``cls``'s fields declared with :func:`ehservo.fields.quantity`."""
    from ehservo.fields import describe, settings_fields

    defaults = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            defaults[f.name] = repr(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            defaults[f.name] = f"{f.default_factory.__name__}()"
        else:
            defaults[f.name] = None  # required
    return {info.name: (describe(info) + ".", defaults[info.name])
            for info in settings_fields(cls)}


class FieldMetadata(griffe.Extension):
    """Each settings field's description, unit and range, read from its declaration."""

    def on_class_members(self, *, cls: griffe.Class, **kwargs) -> None:
        if not cls.path.startswith("ehservo."):
            return
        if _SRC not in sys.path:
            sys.path.insert(0, _SRC)
        try:
            runtime = getattr(importlib.import_module(cls.module.path), cls.name)
        except (ImportError, AttributeError):
            return
        if not (isinstance(runtime, type) and dataclasses.is_dataclass(runtime)):
            return
        for name, (text, default) in field_docs(runtime).items():
            member = cls.members.get(name)
            if isinstance(member, griffe.Attribute):
                member.docstring = griffe.Docstring(text, parent=member)
                member.value = default
