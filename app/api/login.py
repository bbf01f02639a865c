"""The class password on the API (see ``app.web.class_password``): a guard in front of every
route but the health probe and the login, and the login the UI's form posts to."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from html import escape
from urllib.parse import parse_qs, urlsplit

from fastapi import FastAPI, Request, Response
from fastapi.responses import HTMLResponse, RedirectResponse

from ..web.class_password import LOGIN_PATH, WRONG_TRY_DELAY_S, ClassPassword, login_page
from ..web.origins import OriginError, OriginPolicy, normalize
from .errors import ApiError

OPEN_PATHS = ("/api/health", LOGIN_PATH)
MAX_FORM_BYTES = 4096


def add_class_password(app: FastAPI, password: ClassPassword | None) -> None:
    """Without a password nothing changes; with one, the guard and ``POST /api/login``."""
    app.state.password = password
    if password is None:
        return
    app.middleware("http")(_password_guard)

    @app.post(LOGIN_PATH, include_in_schema=False)
    async def login(request: Request) -> Response:
        form = await _form(request)
        given, target = form.get("password", ""), _safe_target(form.get("next", ""), request)
        if password.accepts(given):
            answer = RedirectResponse(target, status_code=303)
            answer.headers["Set-Cookie"] = password.set_cookie(_https(request))
            return answer
        await asyncio.sleep(WRONG_TRY_DELAY_S)  # one guess a second per connection
        page = login_page(LOGIN_PATH, failed=True).replace(
            'value=""', f'value="{escape(target)}"', 1)
        return HTMLResponse(page, status_code=401)


async def _password_guard(request: Request,
                          call_next: Callable[[Request], Awaitable[Response]]) -> Response:
    password: ClassPassword = request.app.state.password
    if request.url.path in OPEN_PATHS or password.admits(request.headers):
        return await call_next(request)
    answer = ApiError(401, "this class needs its password: send 'Authorization: Bearer "
                      "<password>', or log in on the class page").response()
    answer.headers["WWW-Authenticate"] = 'Bearer realm="CBF Lab class"'
    return answer


async def _form(request: Request) -> dict[str, str]:
    """The login form's two fields; anything larger than a form is refused unread."""
    declared = request.headers.get("content-length", "")
    if declared.isdigit() and int(declared) > MAX_FORM_BYTES:
        raise ApiError(413, f"a login form is at most {MAX_FORM_BYTES} bytes")
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_FORM_BYTES:
            raise ApiError(413, f"a login form is at most {MAX_FORM_BYTES} bytes")
    fields = parse_qs(body.decode("utf-8", "replace"), max_num_fields=8)
    return {k: v[0] for k, v in fields.items() if k in ("password", "next") and v}


def _safe_target(target: str, request: Request) -> str:
    """Back to the page the form was on, if it is one of this class's pages; else the API's
    own site root (never another site: no open redirect)."""
    parts = urlsplit(target)
    if not parts.scheme and not parts.netloc and target.startswith("/") \
            and not target.startswith("//"):
        return target
    policy: OriginPolicy = request.app.state.origins
    try:
        origin = normalize(f"{parts.scheme}://{parts.netloc}")
    except OriginError:
        return "/"
    return target if policy.allows(origin, request.headers.get("host")) else "/"


def _https(request: Request) -> bool:
    """Whether the browser reached us over HTTPS (directly, or through a proxy that says so):
    the cookie is then Secure."""
    forwarded = request.headers.get("x-forwarded-proto", "").split(",")[0].strip().lower()
    return request.url.scheme == "https" or forwarded == "https"
