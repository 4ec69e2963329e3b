"""The documentation site (docs/, Sphinx): it builds with warnings as
errors, its API reference holds every public name, no link inside it is
broken, and in headless Chromium its pages load nothing from the network
and render their equations. `make docs` builds the site into
build/docs/html and points GPLVM_IK_DOCS_HTML at it; without that variable
the site is built here, into a temporary folder."""

import dataclasses
import html.parser
import importlib
import inspect
import os
import pathlib
import pkgutil
import re
import subprocess
import sys
import urllib.parse

import pytest

import gplvm_ik
from browser import CHROMIUM, SKIP_REASON, load

ROOT = pathlib.Path(__file__).resolve().parents[2]
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason=SKIP_REASON)
pytest.importorskip("sphinx", reason="Sphinx is not installed (pip install 'gplvm_ik[docs]')")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> pathlib.Path:
    given = os.environ.get("GPLVM_IK_DOCS_HTML")
    if given:
        return pathlib.Path(given)
    out = tmp_path_factory.mktemp("docs") / "html"
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-q", "-b", "html",
                        str(ROOT / "docs"), str(out)], capture_output=True, text=True)
    assert r.returncode == 0, f"the docs do not build cleanly:\n{r.stderr[-4000:]}"
    return out


def public_names():
    """Every public name a user can reach: the package's __all__ (as
    gplvm_ik.NAME), each public module's own classes and functions, and the
    public methods and properties of those classes."""
    modules = ["gplvm_ik"] + [m.name for m in pkgutil.walk_packages(gplvm_ik.__path__, "gplvm_ik.")
                              if not any(part.startswith("_") for part in m.name.split("."))]
    names = {}
    for module_name in modules:
        module = importlib.import_module(module_name)
        if module_name == "gplvm_ik":
            members = {n: getattr(module, n) for n in module.__all__}
        else:
            members = {n: o for n, o in vars(module).items() if not n.startswith("_")
                       and (inspect.isclass(o) or inspect.isfunction(o)) and o.__module__ == module_name}
        for n, obj in members.items():
            if inspect.ismodule(obj):
                continue
            home = "gplvm_ik" if any(getattr(gplvm_ik, a) is obj for a in gplvm_ik.__all__) else module_name
            names[f"{home}.{n}"] = obj
            if inspect.isclass(obj) and not issubclass(obj, BaseException):
                fields = {f.name for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else set()
                for m, value in vars(obj).items():
                    if m.startswith("_") or m in fields:  # dataclass fields: described by the class docstring
                        continue
                    if callable(value) or isinstance(value, (property, classmethod, staticmethod)):
                        names[f"{home}.{n}.{m}"] = value
    return names


def documented(site) -> set:
    from sphinx.util.inventory import InventoryFile
    with open(site / "objects.inv", "rb") as f:
        inventory = InventoryFile.load(f, "", os.path.join)
    return {name for kind, entries in inventory.items() if kind.startswith("py:") for name in entries}


def test_every_public_name_is_in_the_api_reference(site):
    names = public_names()
    assert "gplvm_ik.write_gltf" in names and "gplvm_ik.rotations.slerp" in names  # the walk finds things
    missing = sorted(set(names) - documented(site))
    assert not missing, f"public names missing from the API reference (a docstring each?): {missing}"


class _Links(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        for key in ("href", "src"):
            if a.get(key):
                self.links.append(a[key])


def parse(path):
    p = _Links()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def test_no_link_inside_the_site_is_broken(site):
    pages = sorted(site.rglob("*.html"))
    assert len(pages) > 20
    parsed = {page: parse(page) for page in pages}
    broken, external = [], set()
    for page, p in parsed.items():
        for link in p.links:
            url = urllib.parse.urlsplit(link)
            if url.scheme in ("http", "https", "mailto"):
                external.add(url.netloc)
                continue
            if url.scheme == "data":
                continue
            target = page if not url.path else (page.parent / urllib.parse.unquote(url.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.is_file():
                broken.append(f"{page.relative_to(site)}: {link} (no such file)")
            elif url.fragment and target.suffix == ".html":
                ids = parsed[target].ids if target in parsed else parse(target).ids
                if url.fragment not in ids:
                    broken.append(f"{page.relative_to(site)}: {link} (no such anchor)")
    assert not broken, "\n".join(broken[:40])
    # The site's own pages name only the theme's and the tools' home pages.
    assert external <= {"www.sphinx-doc.org", "github.com", "pradyunsg.me", "furo.readthedocs.io"}, external


def test_the_api_and_guide_pages_exist(site):
    api = (site / "api" / "index.html").read_text(encoding="utf-8")
    for name in ("gplvm_ik.ScaledGPLVM", "gplvm_ik.IKSolver", "gplvm_ik.write_gltf", "gplvm_ik.load_bvh"):
        assert f'id="{name}"' in api, f"{name} is not on the API page"
    for page in ("getting-started", "math", "guides/training", "guides/ik", "guides/realtime", "guides/batches",
                 "guides/posing", "guides/cpp", "guides/formats", "guides/cli", "guides/evaluation", "guides/selection",
                 "guides/goals", "api/rotations", "api/selection",
                 "api/pose"):
        assert (site / f"{page}.html").is_file(), page
    cli = (site / "guides" / "cli.html").read_text(encoding="utf-8")
    for option in ("--gltf", "--inducing", "--scheduler", "--mm-per-unit"):  # generated from the parser
        assert option in cli, option


@needs_chromium
def test_the_site_loads_nothing_from_the_network_and_renders_its_equations(site, tmp_path):
    index = load(tmp_path, (site / "index.html").as_uri())
    assert index.off_machine == [], f"the index made network requests: {index.off_machine}"
    assert index.console_errors == [], index.console_errors
    assert 'href="api/index.html"' in index.dom and 'href="guides/ik.html"' in index.dom
    math = load(tmp_path, (site / "math.html").as_uri(),
                until="document.querySelectorAll('mjx-container').length >= 20")
    assert math.off_machine == [], f"the mathematics page made network requests: {math.off_machine}"
    rendered = len(re.findall(r"<mjx-container", math.dom))
    assert rendered >= 20, f"MathJax rendered {rendered} equations on the mathematics page"
    assert math.console_errors == [], math.console_errors
