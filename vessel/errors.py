"""The project's error tree. Every error a user can cause derives from `SwarmError`.

    SwarmError (Exception)                   base: a sentence for the user, never a traceback
     +-- InputError (ValueError)             something the user supplied is wrong
     |    +-- UserFileError                  a TOML file a user named: missing, syntax, key, type, range
     |    |    +-- ParameterFileError        a vessel parameter file
     |    |    +-- HardwareFileError         a hardware file (vessel.hw.config)
     |    |    +-- FormationFileError        a formation file (formation_config.errors)
     |    |    +-- ScenarioFileError         a scenario file (sim_harness.scenarios)
     |    +-- FrameError                     a servo-card frame that cannot be encoded (vessel.hw.frames)
     |    +-- NmeaError                      an NMEA sentence or line that cannot be used (vessel.hw.nmea)
     |         +-- PacketError               an INS state packet that cannot be used (vessel.hw.nmea)
     +-- WireError (ValueError)              a payload that is not a valid message (swarm.wire.codec)
     +-- LockstepTimeout (TimeoutError)      a vessel did not answer a tick (sim_harness.world)
     +-- GeometryError (ArithmeticError)     a model evaluated where it is undefined (l = 0, det b = 0)

Files are read and checked by `vessel.userfile`. Lower-layer exceptions (OSError,
tomllib.TOMLDecodeError) are mapped with ``raise ... from exc`` so that the command line can print
``str(error)`` and exit non-zero.
"""

from __future__ import annotations

from typing import ClassVar


class SwarmError(Exception):
    """Base of every error this project raises on purpose."""


class InputError(SwarmError, ValueError):
    """Input supplied by a user (file, flag, message) is invalid."""


class UserFileError(InputError):
    """A file a user named cannot be used.

    `path` names the file, `key` the dotted key at fault (None for file-level problems) and `problem`
    the rest of the sentence. Subclasses only set `kind`, the name the message gives the file.
    """

    kind: ClassVar[str] = "file"

    def __init__(self, path: str, key: str | None, problem: str) -> None:
        self.path = path
        self.key = key
        self.problem = problem
        where = f"key '{key}' in {self.kind} '{path}'" if key else f"{self.kind} '{path}'"
        super().__init__(f"{where} {problem}")


class ParameterFileError(UserFileError):
    """A vessel parameter file cannot be used."""

    kind = "vessel parameter file"


class GeometryError(SwarmError, ArithmeticError):
    """A geometric model is undefined at the given configuration."""
