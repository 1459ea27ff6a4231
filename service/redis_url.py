"""Redis URLs that carry secrets (``redis://user:password@host:port/0``, ``rediss://`` for TLS): the form
fit to print, and the start-up check that turns refused credentials into one clear error.

An unreachable Redis is not a start-up error (the API answers 503 and the workers wait for it); refused
credentials or a TLS handshake the client rejects are: waiting does not fix them.
"""

from __future__ import annotations

import ssl
from urllib.parse import parse_qsl, urlencode, urlsplit, urlunsplit

from redis import Redis
from redis.exceptions import AuthenticationError, AuthorizationError, ConnectionError, ResponseError

#: Query parameters of a Redis URL whose values are never printed.
_SECRET_QUERY = {"password", "ssl_password"}


def redact(url: str) -> str:
    """``url`` with its password (and any password query parameter) replaced by ``***``."""
    try:
        u = urlsplit(url)
        netloc = u.netloc
        if u.password is not None:
            userinfo, _, hostport = netloc.rpartition("@")
            user = userinfo.partition(":")[0]
            netloc = f"{user}:***@{hostport}"
        query = urlencode([(k, "***" if k in _SECRET_QUERY else v) for k, v in parse_qsl(u.query)], safe="/*")
        return urlunsplit((u.scheme, netloc, u.path, query, u.fragment))
    except ValueError:  # not a URL we can take apart: print none of it
        return "<unparsable Redis URL>"


class RedisConfigError(RuntimeError):
    """Redis answered but refused this client (credentials, permissions, TLS): a configuration fault."""


def config_error(url: str, exc: BaseException) -> RedisConfigError | None:
    """The configuration fault ``exc`` shows for ``url`` (None when it is only Redis being away)."""
    where = redact(url)
    if isinstance(exc, AuthenticationError | AuthorizationError):
        return RedisConfigError(f"Redis at {where} refused the credentials: {exc} (check the user and password "
                                "in RAILDYN_REDIS_URL)")
    if isinstance(exc, ResponseError) and str(exc).split(" ", 1)[0] in ("NOAUTH", "WRONGPASS", "NOPERM"):
        return RedisConfigError(f"Redis at {where} refused this client: {exc} (check the user, its ACL "
                                "permissions and the password in RAILDYN_REDIS_URL)")
    cause = exc.__cause__ or exc.__context__
    if isinstance(exc, ConnectionError) and isinstance(cause, ssl.SSLError):
        return RedisConfigError(f"TLS to Redis at {where} failed: {cause} (check rediss:// and ssl_ca_certs)")
    return None


def check_redis(url: str, timeout_s: float = 2.0) -> None:
    """Raise ``RedisConfigError`` when Redis at ``url`` refuses this client; nothing when it answers or
    cannot be reached at all."""
    conn = Redis.from_url(url, socket_connect_timeout=timeout_s, socket_timeout=timeout_s, retry=None)
    try:
        conn.ping()
    except Exception as e:
        err = config_error(url, e)
        if err is not None:
            raise err from None
    finally:
        conn.close()
