"""An optional class password in front of every UI page, websocket and API call.

A teacher sets it with ``--password-file FILE`` or ``CBF_LAB_PASSWORD``; without one nothing
changes. With one:

* a browser without the class cookie gets a small login form instead of the lesson page, and
  its websocket handshake is refused (401) before viser sees it;
* the form posts to the API's ``/api/login`` (the API is the one face that reads request
  bodies), which compares in constant time, waits a moment after a wrong try, sets the
  cookie (HttpOnly, SameSite=Strict, Secure behind HTTPS) and sends the browser back to the
  page it came from (only a page the origin policy allows: no open redirect);
* API clients send ``Authorization: Bearer <password>`` or the cookie; ``/api/health`` stays
  open for probes.

The cookie carries a token derived from the password, not the password itself, and the same
for every worker of a class, so a tab that reconnects to another worker stays logged in. The
password never appears in a log line, an address, an error or a command line (workers get it
through their environment).
"""

from __future__ import annotations

import hashlib
import hmac
import os
from collections.abc import Mapping
from dataclasses import dataclass
from http.cookies import CookieError, SimpleCookie
from pathlib import Path

COOKIE = "cbf_lab_class"
ENV = "CBF_LAB_PASSWORD"
TOKEN_ENV = "CBF_LAB_CLASS_TOKEN"  # how a class's supervisor hands its workers the token
LOGIN_PATH = "/api/login"
WRONG_TRY_DELAY_S = 1.0
MAX_LENGTH = 256
_LABEL = b"cbf-lab class password v1\0"


class PasswordError(ValueError):
    """A password file that cannot be read or holds no usable password."""


@dataclass(frozen=True)
class ClassPassword:
    """The class's password, kept only as the token its cookie carries."""

    token: str

    @classmethod
    def of(cls, password: str) -> ClassPassword:
        return cls(_token(password))

    def accepts(self, password: str) -> bool:
        """Constant-time: a wrong guess takes as long as a right one."""
        return hmac.compare_digest(_token(password), self.token)

    def admits(self, headers: Mapping[str, str] | object) -> bool:
        """Whether a request carries the class cookie or ``Authorization: Bearer``."""
        get = getattr(headers, "get", None)
        if get is None:
            return False
        auth = get("Authorization") or get("authorization") or ""
        scheme, _, given = auth.partition(" ")
        if scheme.lower() == "bearer" and given and self.accepts(given.strip()):
            return True
        return hmac.compare_digest(_cookie_value(get("Cookie") or get("cookie") or ""),
                                   self.token)

    def set_cookie(self, secure: bool) -> str:
        """The ``Set-Cookie`` value that logs a browser in (for the class's host, any port)."""
        flags = "; Secure" if secure else ""
        return f"{COOKIE}={self.token}; Path=/; HttpOnly; SameSite=Strict{flags}"


def _token(password: str) -> str:
    return hashlib.sha256(_LABEL + password.encode("utf-8", "surrogatepass")).hexdigest()


def _cookie_value(header: str) -> str:
    try:
        jar = SimpleCookie(header[:8192])
    except CookieError:
        return ""
    morsel = jar.get(COOKIE)
    return morsel.value if morsel is not None else ""


def from_sources(file: Path | None, env: Mapping[str, str] | None = None
                 ) -> ClassPassword | None:
    """``--password-file`` first, else ``CBF_LAB_PASSWORD``; None when neither is given.
    A file's trailing newline is not part of the password."""
    env = os.environ if env is None else env
    if file is not None:
        try:
            text = file.expanduser().read_text("utf-8").rstrip("\r\n")
        except (OSError, UnicodeDecodeError) as err:
            raise PasswordError(f"--password-file {file}: cannot be read "
                                f"({type(err).__name__})") from None
        return _checked(text, f"--password-file {file}")
    text = env.get(ENV)
    return None if text is None else _checked(text, ENV)


def from_supervisor(env: Mapping[str, str] | None = None) -> ClassPassword | None:
    """A class worker's password: the token its supervisor put in its environment."""
    token = (os.environ if env is None else env).get(TOKEN_ENV, "")
    if token and (len(token) != 64 or any(c not in "0123456789abcdef" for c in token)):
        raise PasswordError(f"{TOKEN_ENV}: not a token")
    return ClassPassword(token) if token else None


def _checked(text: str, where: str) -> ClassPassword:
    if not text.strip():
        raise PasswordError(f"{where}: the password is empty")
    if len(text) > MAX_LENGTH or "\n" in text:
        raise PasswordError(f"{where}: one line of at most {MAX_LENGTH} characters")
    return ClassPassword.of(text)


def login_page(api_login_url: str, failed: bool = False) -> str:
    """The form a browser without the cookie sees instead of the lesson page."""
    note = ('<p class="bad">That was not the class password.</p>' if failed else "")
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>CBF Lab · class login</title>
<meta name="viewport" content="width=device-width, initial-scale=1">
<style>body{{font-family:sans-serif;max-width:26em;margin:15vh auto;padding:0 1em}}
input{{font-size:1.1em;padding:.3em;width:100%;box-sizing:border-box;margin:.4em 0}}
button{{font-size:1.1em;padding:.3em 1.2em}}.bad{{color:#b00020}}</style></head>
<body><h1>CBF Lab</h1><p>This class asks for its password.</p>{note}
<form method="post" action="{api_login_url}">
<input type="password" name="password" autocomplete="current-password" autofocus
 aria-label="class password" required maxlength="{MAX_LENGTH}">
<input type="hidden" name="next" id="next" value="">
<button type="submit">Open the class</button></form>
<script>document.getElementById("next").value = location.href;</script>
</body></html>
"""
