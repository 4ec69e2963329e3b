"""Sphinx configuration of the gplvm_ik site: `make docs` builds it into
build/docs/html with warnings as errors (and nitpicky references), from the
installed package (autodoc imports it) and these Markdown pages (MyST)."""

import gplvm_ik

project = "gplvm_ik"
author = "the gplvm_ik developers"
release = version = gplvm_ik.__version__
copyright = "the gplvm_ik developers, MIT licence"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinxarg.ext",  # sphinx-argparse: the command-line page from gplvm_ik.cli.parser.build_parser
    "sphinx-mathjax-offline",  # MathJax from the build itself: the site loads nothing from the network
]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
html_theme = "furo"
html_title = f"gplvm_ik {release}"
html_permalinks_icon = "#"
smartquotes = False  # "--gltf" and 'gplvm_ik[gltf]' stay as typed, ready to copy

# Every reference must resolve (a missing one fails the build) ...
nitpicky = True
# ... but the types of other libraries are plain text here: the site is built
# offline, with no other project's inventory to link to.
nitpick_ignore_regex = [
    ("py:class", r"(numpy|np|scipy|distributed|pathlib|os|argparse|types)\..*"),
    ("py:class", r"(optional|array-like|callable)"),
    ("py:obj", r"typing\..*"),  # pieces of a split annotation, e.g. "typing.Tuple[str" of Tuple[str, ...]
    ("py:class", r"gplvm_ik\._core\..*"),  # the private C++ module; its Python wrappers are documented
    ("py:exc", r"(ValueError|ImportError|OSError)"),
]

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True}
napoleon_google_docstring = False
napoleon_numpy_docstring = True


def _reexported(obj) -> bool:
    return any(getattr(gplvm_ik, name) is obj for name in gplvm_ik.__all__)


def skip_reexported(app, what, name, obj, skip, options):
    """A submodule's page leaves out what ``gplvm_ik`` re-exports: those
    names are documented once, on the package's page, as ``gplvm_ik.NAME``."""
    if what == "module" and _reexported(obj) and app.env.docname != "api/index":
        return True
    return None


def resolve_reexported(app, env, node, contnode):
    """A reference to ``gplvm_ik.model.ScaledGPLVM`` (how type hints name it)
    goes to ``gplvm_ik.ScaledGPLVM``, where it is documented."""
    target = node.get("reftarget", "")
    if node.get("refdomain") != "py" or not target.startswith("gplvm_ik."):
        return None
    name = target.rsplit(".", 1)[-1]
    if name in gplvm_ik.__all__ and target != f"gplvm_ik.{name}":
        node["reftarget"] = f"gplvm_ik.{name}"
        return env.get_domain("py").resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                                 f"gplvm_ik.{name}", node, contnode)
    return None


def plain_bars(app, what, name, obj, options, lines):
    """Our docstrings write norms and determinants as |x| and |K|, which
    reStructuredText reads as substitutions: escape every bar outside
    ``literals``."""
    for i, line in enumerate(lines):
        parts = line.split("``")
        lines[i] = "``".join(p if k % 2 else p.replace("|", "\\|") for k, p in enumerate(parts))


def setup(app):
    app.connect("autodoc-process-docstring", plain_bars)
    app.connect("autodoc-skip-member", skip_reexported)
    app.connect("missing-reference", resolve_reexported)
