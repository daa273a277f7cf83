"""Ranges of configuration values, as annotations the scenario schema (ftc_stack/schema.py) enforces
when a file is read: `window_s: Positive = 10.0`. To the services they are plain floats and ints."""

from typing import Annotated

from annotated_types import Ge, Gt, Le, Lt

Positive = Annotated[float, Gt(0)]
NonNegative = Annotated[float, Ge(0)]
Fraction = Annotated[float, Gt(0), Le(1)]            # (0, 1]
OpenFraction = Annotated[float, Gt(0), Lt(1)]        # (0, 1)
UnitInterval = Annotated[float, Ge(0), Le(1)]        # [0, 1]
Confidence = Annotated[float, Ge(0), Lt(1)]          # [0, 1)
AtLeastUnity = Annotated[float, Ge(1)]
AtLeastOne = Annotated[int, Ge(1)]
Count = Annotated[int, Ge(0)]
