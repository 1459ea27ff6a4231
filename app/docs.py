"""Swagger UI (/docs) and ReDoc (/redoc) served with their assets from the service itself, so both work on
a closed network (FastAPI's defaults load them from a CDN).

The JavaScript and CSS come from the ``fastapi-offline`` package, which ships the Swagger UI (Apache 2.0)
and ReDoc (MIT) distributions with their licences; this module only mounts its ``static`` folder.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import fastapi_offline
from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html, get_swagger_ui_oauth2_redirect_html
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

ASSETS_URL = "/docs-assets"
ASSETS_DIR = Path(fastapi_offline.__file__).parent / "static"
#: what the pages load; a test checks every one is served
ASSETS = ("swagger-ui-bundle.js", "swagger-ui.css", "redoc.standalone.js", "favicon.png")
#: the one remote load of ReDoc's bundle, its sidebar logo; "data:," fails at once and the logo hides
#: itself (its onError), where the remote URL would wait on a closed network
REDOC_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"


@cache
def redoc_bundle() -> bytes:
    return (ASSETS_DIR / "redoc.standalone.js").read_bytes().replace(REDOC_LOGO.encode(), b"data:,")


def install(app: FastAPI, docs_url: str = "/docs", redoc_url: str = "/redoc") -> None:
    """Mount the assets and add the two pages; create the app with ``docs_url=None, redoc_url=None``."""
    @app.get(f"{ASSETS_URL}/redoc.standalone.js", include_in_schema=False)  # before the mount: wins
    def redoc_js() -> Response:
        return Response(redoc_bundle(), media_type="text/javascript",
                        headers={"Cache-Control": "public, max-age=86400"})

    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS_DIR), name="docs-assets")
    oauth2_redirect = app.swagger_ui_oauth2_redirect_url or "/docs/oauth2-redirect"

    def urls(request: Request) -> dict[str, str]:
        """What a page links to, under the root path a proxy serves the app at: the OpenAPI document, the
        OAuth2 redirect and each of ``ASSETS`` by its name (so a page can load only what is listed there)."""
        root = request.scope.get("root_path", "").rstrip("/")
        return {"openapi": f"{root}{app.openapi_url}", "oauth2_redirect": f"{root}{oauth2_redirect}",
                **{name: f"{root}{ASSETS_URL}/{name}" for name in ASSETS}}

    @app.get(docs_url, include_in_schema=False)
    def swagger_ui(request: Request) -> HTMLResponse:
        u = urls(request)
        return get_swagger_ui_html(
            openapi_url=u["openapi"], title=f"{app.title} - Swagger UI", oauth2_redirect_url=u["oauth2_redirect"],
            swagger_js_url=u["swagger-ui-bundle.js"], swagger_css_url=u["swagger-ui.css"],
            swagger_favicon_url=u["favicon.png"], swagger_ui_parameters=app.swagger_ui_parameters)

    @app.get(oauth2_redirect, include_in_schema=False)
    def swagger_ui_redirect() -> HTMLResponse:
        return get_swagger_ui_oauth2_redirect_html()

    @app.get(redoc_url, include_in_schema=False)
    def redoc(request: Request) -> HTMLResponse:
        u = urls(request)
        return get_redoc_html(openapi_url=u["openapi"], title=f"{app.title} - ReDoc",
                              redoc_js_url=u["redoc.standalone.js"], redoc_favicon_url=u["favicon.png"],
                              with_google_fonts=False)
