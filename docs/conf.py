"""Sphinx configuration: the hand-written pages (Markdown, through MyST) and the API
reference generated from the docstrings (docs/api/, one page per subpackage).

Build: ``pip install '.[docs]' && sphinx-build -W -b html docs docs/_build/html``
(``-W``: a warning is an error; tests/test_api_reference.py builds it so).
"""

from __future__ import annotations

import re

from sphinx import addnodes
from sphinx.transforms.post_transforms import SphinxPostTransform

project = "arsmc"
author = "the arsmc authors"
copyright = "the arsmc authors"  # Sphinx's name for it

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "sweeps/**"]

# Google-style docstrings (Args:, Returns:, Raises:, Attributes:)
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_ivar = True
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_format = "short"
autodoc_preserve_defaults = True
# The package annotates in Python's syntax, never in ``# type:`` comments: reading every
# function's source for such comments took a twentieth of the build (Sphinx >= 8.2).
autodoc_use_type_comments = False
# pinocchio and numba are real imports: the reference documents the package a user
# installs, imported as it runs.

myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

html_theme = "alabaster"
html_static_path: list[str] = []


# Docstrings write |e| for an absolute value and ||x|| for a norm, as the paper does; to
# reStructuredText a |word| is a substitution. Outside ``literals`` every bar is escaped.
_LITERAL = re.compile(r"(``.*?``)")


def _bars(app, what, name, obj, options, lines):  # Sphinx's signature
    for i, line in enumerate(lines):
        parts = _LITERAL.split(line)
        lines[i] = "".join(p if p.startswith("``") else p.replace("|", "\\|") for p in parts)


class _Unresolvable(SphinxPostTransform):
    """Type names no object of the reference can match (``float``, ``np.ndarray``) left
    as the text they are, before Sphinx resolves references: its Python domain looks each
    one up by scanning every documented name for a suffix (``autodoc_typehints =
    "description"`` marks the field types so), which took a fifth of the build. A name
    that some documented object's name ends with is left to Sphinx, so every link it
    would make is still made; with ``nitpicky``, where Sphinx warns about every missing
    name, nothing is left out."""

    default_priority = 5  # Sphinx's ReferencesResolver: 10
    # The names' suffixes, made once per build: keyed by the domain's dict of objects,
    # which a build reads whole before it writes (kept here, not on the environment,
    # which an incremental build unpickles with other objects under the same count).
    _suffixes: tuple[tuple[int, int], set[str]] = ((0, -1), set())

    def run(self, **kwargs):
        if self.config.nitpicky:  # then Sphinx warns about every missing name: let it
            return
        objects = self.env.domains["py"].objects
        key = (id(objects), len(objects))
        if _Unresolvable._suffixes[0] != key:
            names = {
                "." + ".".join(parts[i:])
                for name in objects
                for parts in [name.split(".")]
                for i in range(len(parts))
            }
            _Unresolvable._suffixes = (key, names)
        suffixes = _Unresolvable._suffixes
        for node in list(self.document.findall(addnodes.pending_xref)):
            if node.get("refdomain") != "py" or not node.get("refspecific"):
                continue
            if isinstance(node[0], addnodes.pending_xref_condition):
                continue
            target = node["reftarget"].removesuffix("()")
            if target and target not in objects and "." + target not in suffixes[1]:
                node.replace_self(node[0].deepcopy())


def setup(app):
    app.connect("autodoc-process-docstring", _bars)
    app.add_post_transform(_Unresolvable)
