"""The contract of a track type and the registry that every reader of track types takes them from.

A track type is one module that defines a :class:`TrackSpec` subclass decorated with :func:`register`,
and one name in the import line of ``raildyn_core/track/__init__.py`` (that line fixes the order of the
scenario schema's ``oneOf``). From the registry come:

- the scenario schema's discriminated union ``track`` (:func:`track_union`, by the ``type`` tag);
- the tags the API's problem messages strip from a field's location and the message naming the choices
  (:data:`TRACK_TYPES`, ``raildyn_core.track.TRACK_TAGS``);
- the irregularity, the front wheelset's start, the default duration and evaluation window, the title
  and the checks at the scenario's speed: the methods below, called by the scenario and the simulation.

The subclass declares ``type: Literal["tag"]`` (the tag is read from it) and its own fields, in the units
of the request (mm, m, Hz), and implements the abstract methods; the others have defaults that suit a
track without a preferred window or speed-dependent bound.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import TYPE_CHECKING, Annotated, Any, Literal, TypeVar, Union, get_args, get_origin

from pydantic import Field

from raildyn_core.request_base import Request

if TYPE_CHECKING:
    from raildyn_core.track.base import Irregularity


class TrackSpec(Request):
    """The request part describing one track (the scenario's ``track``), amplitudes in mm."""

    type: str  # narrowed by each type to its Literal tag

    @abstractmethod
    def irregularity(self, speed_ms: float, duration_s: float) -> Irregularity:
        """The alignment zeta(s) (m) this spec describes, at the vehicle speed over the run's duration.
        ValueError for what the schema could not refuse (the message names the field)."""

    @abstractmethod
    def front_wheelset_start(self, a_c: float, a_b: float) -> float:
        """Abscissa s0 (m) of the front wheelset at t = 0 (a_c, a_b: half distances between the bogie
        pivots and between the axles of a bogie, m)."""

    @abstractmethod
    def default_duration_s(self, speed_ms: float) -> float:
        """Run length, s, when the scenario gives none: long enough for the type to show its response."""

    @abstractmethod
    def describe(self, speed_ms: float) -> str:
        """The track in a few words, for the run's title (figures, report labels)."""

    def default_evaluation_start_s(self, duration_s: float) -> float:
        """Start of the window for maxima and RMS, s, when the scenario gives none: the whole run."""
        return 0.0

    def check_at_speed(self, speed_kmh: float) -> None:
        """Refuse (PydanticCustomError with ctx "field") a value that is valid alone but not at this speed."""

    @property
    def resolved(self) -> bool:
        """False while the spec stands for data the service fills in at admission (a stored track's id):
        the checks that need the data wait until then."""
        return True


#: tag -> track type, in registration order (the order of the import line in track/__init__.py)
TRACK_TYPES: dict[str, type[TrackSpec]] = {}

T = TypeVar("T", bound=type[TrackSpec])


def tag_of(cls: type[TrackSpec]) -> str:
    """The tag a track type declares: its ``type: Literal["tag"]``."""
    ann = cls.model_fields["type"].annotation
    args = get_args(ann)
    if get_origin(ann) is not Literal or len(args) != 1 or not isinstance(args[0], str):
        raise TypeError(f"{cls.__name__}.type must be declared Literal['<tag>'], not {ann!r}")
    return args[0]


def register(cls: T) -> T:
    """Class decorator: add a track type to :data:`TRACK_TYPES` (its tag must be new)."""
    tag = tag_of(cls)
    if tag in TRACK_TYPES and TRACK_TYPES[tag] is not cls:
        raise ValueError(f"track type {tag!r} is registered already ({TRACK_TYPES[tag].__name__})")
    TRACK_TYPES[tag] = cls
    return cls


def track_union() -> Any:
    """The scenario's ``track`` annotation: the registered types as a union discriminated by ``type``."""
    if not TRACK_TYPES:
        raise RuntimeError("no track type is registered (import raildyn_core.track)")
    return Annotated[Union[tuple(TRACK_TYPES.values())], Field(discriminator="type")]  # noqa: UP007
