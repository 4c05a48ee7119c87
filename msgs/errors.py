"""The one error type a decoder raises: it names the message and the field that is wrong."""


class MessageError(ValueError):
    """A payload that does not decode into its contract (bad JSON, missing field, wrong type/range)."""
