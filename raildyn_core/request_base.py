"""The base of every request model, in a module of its own so that request parts defined outside
``scenario`` (the contact geometry) can use it without importing the scenario."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, BeforeValidator, ConfigDict
from pydantic_core import PydanticCustomError

#: pydantic error type of a request that is well formed but larger than the service accepts (413)
LIMIT_EXCEEDED = "limit_exceeded"


def limit_error(message: str) -> PydanticCustomError:
    return PydanticCustomError(LIMIT_EXCEEDED, message)


class Request(BaseModel):
    """The base of every request model (scenario, analyses, batches, the service's bodies): one strictness.

    extra="forbid": a misspelt field is refused, not ignored. strict: a JSON true is not 1.0 and "100" is
    not a speed; integers still count as floats. allow_inf_nan=False: NaN and infinities are refused at
    the field instead of failing a run later.
    """

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)


def integral(v: object) -> object:
    # JSON has one number type: JSON Schema's "integer" is any number with a zero fractional part, so 2.0 is
    # the integer 2 (as a client that writes every number as a double sends it); 2.5, true or "2" stay errors
    if type(v) is float and v.is_integer():
        return int(v)
    return v


#: an integer field of a request: an int, or a float with a zero fractional part (JSON Schema's integer),
#: validated strictly after that; the model holds and dumps an int, so 2.0 and 2 give the same fingerprint
JsonInt = Annotated[int, BeforeValidator(integral)]
