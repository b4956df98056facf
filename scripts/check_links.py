#!/usr/bin/env python3
"""Checks every link of the built book (`mdbook build docs`, into docs/book).

Each relative `href` and `src` of every HTML page must name a file that
exists (inside the book, or in the repository beside it: the figures are
linked from `analysis/`), and a link's `#anchor` must be an `id` of the page
it names. External links (http, https, mailto) and links from the site's root (mdBook's
404 page) are not followed: the machines
CI runs on reach no network but the package registries. Exits non-zero,
listing every broken link, if any is.

    python3 scripts/check_links.py [docs/book]
"""
import html.parser
import pathlib
import sys
import urllib.parse

ROOT = pathlib.Path(__file__).resolve().parent.parent


class Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        for name, value in attrs:
            if name == "id" and value:
                self.ids.add(value)
            if name in ("href", "src") and value:
                self.links.append(value)


def parse(path):
    page = Page()
    page.feed(path.read_text(errors="replace"))
    return page


def main():
    book = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "book"
    pages = sorted(book.rglob("*.html"))
    if not pages:
        sys.exit(f"check_links: no HTML under {book}: run `mdbook build docs` first")
    parsed = {p.resolve(): parse(p) for p in pages}
    broken, checked = [], 0
    for path, page in parsed.items():
        for link in page.links:
            url = urllib.parse.urlparse(link)
            if url.scheme or link.startswith("/"):
                continue  # external, or relative to wherever the book is served (mdBook's 404 page)
            checked += 1
            target = path if not url.path else (path.parent / urllib.parse.unquote(url.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{path.relative_to(book.resolve())}: {link} (no file)")
                continue
            if url.fragment and target.suffix == ".html":
                ids = parsed[target].ids if target in parsed else parse(target).ids
                if url.fragment not in ids:
                    broken.append(f"{path.relative_to(book.resolve())}: {link} (no #{url.fragment})")
    for b in broken:
        print(b)
    print(f"check_links: {checked} links in {len(pages)} pages, {len(broken)} broken")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
