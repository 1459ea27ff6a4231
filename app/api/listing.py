"""Listing of the caller's own objects (``GET /scenarios``, ``GET /batches``, ``GET /analysis/domain``):
ids from the owner's index (``service.storage.owners``), oldest first, one page at a time."""

from __future__ import annotations

from typing import Annotated

from fastapi import Query
from pydantic import BaseModel, Field

from app.api.common import WHOLE
from app.quota import current_owner
from service.storage import Storage

#: Ids in one page of a listing by default, and the most one page may have.
DEFAULT_LIMIT = 100
MAX_LIMIT = 1000

OffsetQuery = Annotated[int, Query(ge=0, le=10**9, description="first id of the page"), WHOLE]
LimitQuery = Annotated[int, Query(ge=1, le=MAX_LIMIT, description="ids in the page"), WHOLE]


class OwnedPage(BaseModel):
    total: int = Field(description="how many the calling API key holds (objects stored before owners existed "
                                   "are not listed, though still served by id)")
    offset: int
    limit: int
    ids: list[str] = Field(description="ids in the order the key first submitted them")


def owned_page(store: Storage, kind: str, offset: int, limit: int) -> OwnedPage:
    owner = current_owner.get()
    total, ids = store.owned(owner, kind, offset, limit) if owner is not None else (0, [])
    return OwnedPage(total=total, offset=offset, limit=limit, ids=ids)
