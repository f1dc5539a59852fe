"""The Jinja2 environment of the reports (templates are package data in ``templates/``).

Both reports are pages of :func:`page`: one stylesheet, the title, a table of
contents taken from the ``<h2 id>``/``<h3 id>`` headings of the body (so it
always lists the sections the body has, extra ones included), the body.
"""
from __future__ import annotations

import functools
import re
from importlib import resources

from markupsafe import Markup

from loadshare import __version__
from loadshare.report.tables import Interval

_HEADING = re.compile(r'<h([23]) id="([^"]+)">(.*?)</h\1>', re.S)
_TAG = re.compile(r"<[^>]+>")
_NUMERIC = re.compile(r"^[+\-−]?[\d,]*\.?\d+( ?%)?$|^–$")


@functools.lru_cache(maxsize=1)
def environment():
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("loadshare.report", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"], default_for_string=True),
                             trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    env.tests["interval"] = lambda c: isinstance(c, Interval)
    env.tests["numeric_text"] = lambda c: isinstance(c, str) and bool(_NUMERIC.match(c.strip()))
    return env


def stylesheet() -> str:
    return resources.files("loadshare.report").joinpath("templates/report.css").read_text(encoding="utf-8")


def render(name: str, **context) -> Markup:
    """A template rendered to HTML (safe to place in another template)."""
    return Markup(environment().get_template(name).render(**context))


def toc(body: str) -> list:
    """``[{"id", "title", "children": [...]}]`` of the body's h2 and h3 headings with an id."""
    out = []
    for level, hid, text in _HEADING.findall(body):
        item = {"id": hid, "title": Markup(_TAG.sub("", text)).unescape(), "children": []}
        if level == "2" or not out:
            out.append(item)
        else:
            out[-1]["children"].append(item)
    return out


def page(title: str, body: str, meta: str = "") -> str:
    """A standalone HTML page: stylesheet, title, table of contents, body."""
    body = Markup(body)
    return render("page.html.j2", title=title, meta=meta, body=body, toc=toc(body), css=Markup(stylesheet()),
                  version=__version__)
