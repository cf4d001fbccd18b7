"""Python client of the eagermot tracker: the messages of docs/wire.md as dataclasses with the
tracker's strict CBOR codec (``eagermot.messages``) and a Zenoh client (``eagermot.client``)."""

from .messages import *  # noqa: F401,F403
from .messages import SCHEMA_VERSION, WireError, decode, encode, from_dict, to_dict  # noqa: F401

__all__ = ["Client", "SCHEMA_VERSION", "WireError", "decode", "encode", "from_dict", "to_dict"]


def __getattr__(name):
    # The client imports zenoh; the codec alone does not need it.
    if name == "Client":
        from .client import Client

        return Client
    raise AttributeError(name)
