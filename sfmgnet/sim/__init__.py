"""The synthetic crowd: the crossing-passageways scenario and the batched SFMG simulator."""
