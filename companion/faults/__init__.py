"""Fault injection: the landing under bad links, bad sensors and weather (docs/faults.md)."""

from companion.faults.injectors import COUNT_NAMES, FaultCounts
from companion.faults.profiles import (COMBINATIONS, PROFILES, FaultProfile, FaultSpecError,
                                       describe, parse_faults)
from companion.faults.trial import TrialFaults

__all__ = ["COMBINATIONS", "COUNT_NAMES", "PROFILES", "FaultCounts", "FaultProfile",
           "FaultSpecError", "TrialFaults", "describe", "parse_faults"]
