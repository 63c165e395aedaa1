"""Replay of recorded inputs through the plant and identification of the engine model
from step-load records (paper §4.1 and §5: coefficients of eq. 7 and the static
characteristics f1..f3, checked by Theil's coefficient, written as a profile and ``.xml``)."""
