"""Domain errors of the physics core: what was given, and what is allowed."""

from __future__ import annotations


class ParameterError(ValueError):
    """A parameter value that the model refuses, naming the parameter, the value and the rule."""

    def __init__(self, name: str, value: object, allowed: str, source: str = '',
                 origin: str = '') -> None:
        """`source`: where the value was given (`(in SOURCE)`); `origin`, when given instead,
        says in full where the values came from (`(ORIGIN)`, e.g. "the default; ... from -p")."""
        self.name = name
        self.value = value
        self.allowed = allowed
        self.source = source
        where = f' ({origin})' if origin else f' (in {source})' if source else ''
        super().__init__(f'parameter {name!r} = {value!r}{where}: {allowed}')


class ParamsFileError(ValueError):
    """A parameter file that cannot be read or has no section for the node."""
